"""Shot analysis: per-frame luminance histograms, scene cuts and the exposure curve of a shot.

A shot is known whole before it is processed, so exposure can adapt looking ahead and behind, and a cut can
reset it instead of pumping across it. :func:`clfx.analysis.analyze` reads what it needs of each frame - the histogram of
its luminance (an OpenCL kernel, ``histogram.cl``; a small readback), the median depth and the camera where
they exist - and :class:`ShotAnalysis` holds the result; its JSON (``clfx analyze SHOT -o shot.json``) is
the source of truth for a run, so every chunking of the shot meters it alike.

* **Histogram**: ``HIST_BINS`` bins of log2 Rec.709 luminance over [``HIST_LO``, ``HIST_HI``) (bin 0 also
  holds black, negative and non-finite pixels).
* **Metering**: the mean log2 luminance of the pixels between the ``low_percentile`` and ``high_percentile``
  of the histogram (bin centres; a straddled bin counts with the share inside), as the metered EV.
* **Cuts**: frame t starts a new shot when the histograms of t - 1 and t differ in shape by more than
  ``cut_histogram`` EV (:func:`histogram_distance`: brightness aligned, so a light change is no cut), or the
  median depth changes by more than ``cut_depth`` stops (|log2 ratio|), or the camera moves more than
  ``cut_camera`` scene units.
* **Exposure**: per frame the target ``compensation + log2(0.18) - metered``, clamped to [min_ev, max_ev];
  the goal is the mean target over the frame and the next ``look_ahead`` frames of its shot; the exposure
  starts each shot at its first goal and then moves towards the goal by at most ``speed_up`` (brighter) or
  ``speed_down`` (darker) EV per second at ``fps``: it reaches a step's new level in |step| / speed seconds and
  never overshoots it. A shot of constant brightness keeps one exposure.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from clfx.errors import InputError, SettingsError, shown
from clfx.files import read_input_text, write_file_atomically
from clfx.settings import AutoExposure


def output_stem(output: str) -> str:
    """An output pattern's file name up to its frame token, without trailing separators (out/shot.%04d.exr ->
    shot; "shot" when nothing is left)."""
    return re.split(r"%0?\d*d|#+|@+", Path(output).name)[0].rstrip("._-") or "shot"


def analysis_path(output: str) -> Path:
    """Where ``clfx process --auto-exposure`` keeps the shot analysis it makes: beside the output, named after
    the output's name up to its frame token (out/shot.%04d.exr -> out/shot.analysis.json)."""
    return Path(output).parent / f"{output_stem(output)}.analysis.json"

HIST_BINS = 128
HIST_LO, HIST_HI = -16.0, 16.0
SCHEMA = "clfx-shot-analysis/1"
_MIDDLE_GREY_EV = math.log2(0.18)


#: the auto-exposure settings that meter a shot (all of clfx.settings.AutoExposure but its switch and file): what
#: an analysis records
METERING_FIELDS = tuple(f.name for f in dataclasses.fields(AutoExposure) if f.name not in ("enabled", "shot_analysis"))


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


def histogram_distance(a: np.ndarray, b: np.ndarray, lo: float = HIST_LO, hi: float = HIST_HI) -> float:
    """How differently two frames' luminance is distributed, whatever their brightness: the earth mover's
    distance, in EV, between the two histograms after the first is moved to the second's mean log luminance.
    0 for the same picture under another exposure or light level (a light change is no cut); an exposure that
    changes alone moves every pixel alike."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.sum() <= 0 or b.sum() <= 0:
        return 0.0 if a.sum() == b.sum() else float(hi - lo)
    a, b = a / a.sum(), b / b.sum()
    n = len(a)
    centres = np.arange(n) + 0.5
    shift = float((b * centres).sum() - (a * centres).sum())  # in bins
    edges = np.arange(n + 1, dtype=np.float64)
    ca, cb = np.concatenate([[0.0], np.cumsum(a)]), np.concatenate([[0.0], np.cumsum(b)])
    x = np.linspace(0.0, n, 8 * n + 1)  # the two distribution functions compared on a finer grid
    gap = np.abs(np.interp(x - shift, edges, ca) - np.interp(x, edges, cb))
    return float(gap.mean() * (hi - lo))


def detect_cuts(histograms: np.ndarray, depths: list[float | None], cameras: list[np.ndarray | None],
                m: AutoExposure) -> list[int]:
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


def exposure_curve(metered: list[float], cuts: list[int], m: AutoExposure) -> list[float]:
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
    metering: AutoExposure = field(default_factory=AutoExposure)
    #: frames of the shot that could not be read (skipped): temporal accumulation starts a new history after each
    missing: list[int] = field(default_factory=list)

    @property
    def shot_frames(self) -> list[int]:
        """Every frame of the shot in order, the missing ones included."""
        return sorted(set(self.frames) | set(self.missing))

    def exposure_of(self, frame: int) -> float:
        try:
            return self.exposure[self.frames.index(frame)]
        except ValueError:
            raise InputError(f"frame {frame} is not in the shot analysis (frames {self.frames[0]}-{self.frames[-1]})") from None

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "frames": self.frames, "missing": self.missing, "cuts": self.cuts,
                "exposure_ev": self.exposure,
                "metered_ev": self.metered, "median_depth": self.median_depth,
                "metering": {k: getattr(self.metering, k) for k in METERING_FIELDS},
                "histogram": {"bins": int(self.histograms.shape[1]), "lo": HIST_LO, "hi": HIST_HI,
                              "counts": self.histograms.astype(int).tolist()}}

    def save(self, path: str | Path) -> None:
        write_file_atomically(Path(path), (json.dumps(self.to_dict(), indent=1) + "\n").encode())

    @classmethod
    def load_cached(cls, path: str | Path) -> "ShotAnalysis":
        """:meth:`load`, kept while the file's modification time and size stay the same."""
        try:
            st = Path(path).stat()
        except OSError as exc:
            raise InputError(f"shot analysis {shown(path)}: cannot be read ({exc.strerror or exc})") from None
        return _load_cached(str(path), st.st_mtime_ns, st.st_size)

    @classmethod
    def load(cls, path: str | Path) -> "ShotAnalysis":
        text = read_input_text(path, "shot analysis")
        try:
            doc = json.loads(text, parse_constant=_no_constant)
        except RecursionError:
            raise InputError(f"shot analysis {shown(path)}: not valid JSON (nested too deeply)") from None
        except ValueError as exc:  # json's own message says where; _no_constant's names NaN or Infinity
            raise InputError(f"shot analysis {shown(path)}: not valid JSON ({str(exc)[:80]})") from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
            raise InputError(f"shot analysis {shown(path)}: not a {SCHEMA} file")
        try:
            frames = [int(f) for f in doc["frames"]]
            hist = np.asarray(doc["histogram"]["counts"], np.int64)
            out = cls(frames, hist, [float(v) for v in doc["metered_ev"]], [int(c) for c in doc["cuts"]],
                      [float(v) for v in doc["exposure_ev"]], list(doc.get("median_depth", [])),
                      AutoExposure(**{k: v for k, v in doc.get("metering", {}).items() if k in METERING_FIELDS}),
                      [int(f) for f in doc.get("missing", [])])
        except (KeyError, TypeError, ValueError, SettingsError) as exc:
            raise InputError(f"shot analysis {shown(path)}: malformed ({type(exc).__name__}: "
                             f"{str(exc)[:120]})") from None
        problem = out.problem()
        if problem:
            raise InputError(f"shot analysis {shown(path)}: {problem}; run clfx analyze again")
        return out

    def problem(self) -> str | None:
        """What makes this analysis unusable, or None: an analysis is data from a file, checked like any input
        (finite numbers in range, frames and cuts consistent), so a bad value fails the run in one line before
        any frame is written instead of giving a black frame."""
        n = len(self.frames)
        if n == 0:
            return "it lists no frames"
        if not (len(self.exposure) == len(self.metered) == len(self.histograms) == n):
            return "its per-frame lists differ in length"
        if self.median_depth and len(self.median_depth) != n:
            return "its median_depth list differs in length from its frames"
        if any(b <= a for a, b in zip(self.frames, self.frames[1:])):
            return "its frames are not in increasing order without repeats"
        if set(self.missing) & set(self.frames):
            return "a frame is both metered and missing"
        if not set(self.cuts) <= set(self.frames) or self.frames[0] in self.cuts:
            return "a cut is not one of its frames after the first"
        if self.histograms.ndim != 2 or self.histograms.shape[1] != HIST_BINS or (self.histograms < 0).any():
            return f"its histogram is not {HIST_BINS} counts of zero or more per frame"
        m = self.metering
        for name, values, lo, hi in (("exposure_ev", self.exposure, m.min_ev - 1e-6, m.max_ev + 1e-6),
                                     ("metered_ev", self.metered, HIST_LO, HIST_HI)):
            bad = next((k for k, v in enumerate(values) if not (math.isfinite(v) and lo <= v <= hi)), None)
            if bad is not None:
                return (f"{name} of frame {self.frames[bad]} is {values[bad]!r}, not a finite number in "
                        f"[{lo:g}, {hi:g}]")
        depths = [d for d in self.median_depth if d is not None]
        if any(not isinstance(d, (int, float)) or not (math.isfinite(d) and d >= 0) for d in depths):
            return "a median_depth is not a finite distance"
        return None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, _mtime: int, _size: int) -> ShotAnalysis:
    return ShotAnalysis.load(path)
