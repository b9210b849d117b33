"""Temporal accumulation of SSAO and SSGI: the host's side (what temporal.cl reads, and which frames it may).

A frame ``t`` of a shot averages its own SSAO / SSGI result (after the pass's spatial blur) with the results of
up to ``W`` = ``temporal.frames`` earlier frames, each reprojected into ``t`` with the two cameras and ``t``'s
depth (or followed back along a renderer's motion vectors) and taken only where the earlier frame saw the same
surface (temporal.cl has the tests). The earlier frames'
*own* results are kept (a ring of ``W + 1`` slots on the device), never their accumulated ones, so what a
frame writes depends on the inputs of frames ``t - W .. t`` alone: a chunk of a shot that starts ``W`` frames
early (processing those frames without writing them, :func:`run_order`) reproduces a sequential run bit for
bit. Each frame's noise is its own (turned by :func:`frame_offset` of the frame number), which is what lets
the average converge; with temporal accumulation off the noise is the same on every frame, as before.

A history is a run of consecutive frames of the shot's frame list within one shot: it starts again at a
scene cut (the shot analysis's cuts, or a camera jump of more than ``auto_exposure.cut_camera`` when there
is no analysis), after a frame that is missing or failed, and where the frame size changes.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from clfx.camera import Camera

log = logging.getLogger(__name__)

#: floats per history entry in the table temporal.cl reads: the 3x4 transform from the frame's view space to
#: the earlier frame's (rows), that frame's (fx, fy, cx, cy), and (ring slot, weight, 0, 0)
ENTRY_FLOATS = 20


#: the R2 sequence's steps (Roberts 2018: the plastic number's 1 / g and 1 / g^2), frame to frame
R2_STEP = (0.7548776662466927, 0.5698402909980532)


def accumulates(settings, effect: str | None = None) -> bool:
    """Whether ``settings`` accumulate ``effect`` ("ssao" or "ssgi"; None: either) over a shot: temporal
    accumulation on, and the effect both on and chosen (``temporal.ssao``, ``temporal.ssgi``)."""
    t = settings.temporal
    return t.enabled and any(getattr(t, e) and getattr(settings, f"{e}_enabled") for e in
                             ((effect,) if effect else ("ssao", "ssgi")))


def frame_offset(frame: int) -> tuple[float, float]:
    """The offset that turns a frame's noise under temporal accumulation: frame ``frame``'s point of the R2
    sequence, (0.5 + frame * R2_STEP) mod 1, computed in float64 (the same on every host). Consecutive frames'
    offsets spread evenly over the unit square, so a window of frames samples the noise's rotations and
    jitters evenly - random per-frame seeds leave some windows badly stratified."""
    return tuple(math.fmod(0.5 + frame * step, 1.0) for step in R2_STEP)


@dataclass(frozen=True)
class Entry:
    """An earlier frame held in the ring: its number, ring slot and camera."""

    frame: int
    slot: int
    camera: Camera


@dataclass(frozen=True)
class TemporalFrame:
    """What the temporal passes of one frame need: the frame's noise offset, the ring slot its own results go
    to, the ring's size, and the earlier frames to average, newest first."""

    frame: int
    offset: tuple[float, float]
    slot: int
    slots: int
    history: tuple[Entry, ...] = ()
    tapered: bool = True  # weights falling with age (temporal.weights = tapered), else all 1 (box)

    def weight(self, age: int) -> float:
        """The weight of the earlier frame ``age`` frames back (the frame's own weighs 1): tapered,
        (W + 1 - age) / (W + 1) for the window W = slots - 1, so that a frame leaving the window has nearly no
        weight left and the average changes smoothly from frame to frame; box, 1."""
        return (self.slots - age) / self.slots if self.tapered else 1.0

    def without_history(self) -> "TemporalFrame":
        """The same frame starting a new history."""
        return TemporalFrame(self.frame, self.offset, self.slot, self.slots, (), self.tapered)

    def key(self) -> tuple:
        """What a compiled graph's arguments depend on (the cameras' matrices included)."""
        return (self.frame, self.offset, self.slot, self.slots, self.tapered,
                tuple((e.frame, e.slot, _camera_key(e.camera)) for e in self.history))

    def table(self, camera: Camera) -> np.ndarray:
        """The history table (float32, one row of :data:`ENTRY_FLOATS` per earlier frame, at least one row) for
        the frame seen by ``camera``: each entry maps this frame's view space into the earlier frame's (computed
        in float64: world coordinates far from the origin keep their precision)."""
        rows = np.zeros((max(1, len(self.history)), ENTRY_FLOATS), np.float64)
        v2w = camera.view_to_world()
        for k, e in enumerate(self.history):  # (a history holds frames of one size: History starts anew otherwise)
            cam = e.camera
            w2v = np.asarray(cam.world_to_view, np.float64) if cam.world_to_view is not None else np.eye(4)
            m = w2v @ v2w
            rows[k, :12] = m[:3, :4].reshape(12)
            rows[k, 12:16] = (cam.fx, cam.fy, cam.cx, cam.cy)
            rows[k, 16] = e.slot
            rows[k, 17] = self.weight(k + 1)
        return rows.astype(np.float32)


def _camera_key(c: Camera) -> tuple:
    return (c.width, c.height, c.fx, c.fy, c.cx, c.cy,
            None if c.world_to_view is None else np.asarray(c.world_to_view, np.float64).tobytes())


def camera_jump(a: Camera, b: Camera) -> float:
    """How far the camera moved between two frames (scene units; 0 when either has no pose)."""
    if a.world_to_view is None or b.world_to_view is None:
        return 0.0
    pa, pb = a.view_to_world()[:3, 3], b.view_to_world()[:3, 3]
    return float(np.linalg.norm(pa - pb))


@dataclass
class History:
    """The host's record of the ring: which earlier frames it holds, in which slots (newest last).

    :meth:`advance` is called once per processed frame, in the shot's order; it decides whether the frame
    continues the history (and which earlier frames it may average) or starts a new one, and returns the
    frame's :class:`TemporalFrame`. ``cut_camera``: a camera jump farther than this starts a new history
    (used when no shot analysis gives the cuts; 0 turns it off).
    """

    window: int
    cut_camera: float = 0.0
    tapered: bool = True
    entries: list[Entry] = field(default_factory=list)
    size: tuple[int, int] | None = None
    _next_slot: int = 0

    @property
    def slots(self) -> int:
        return self.window + 1

    def reset(self) -> None:
        """Start a new history: the next frame averages nothing earlier."""
        self.entries = []

    def advance(self, frame: int, camera: Camera, *, cut: bool = False) -> TemporalFrame:
        """The temporal inputs of ``frame`` (seen by ``camera``), and record it as the newest entry. ``cut``:
        the frame starts a new shot."""
        size = (camera.width, camera.height)
        if cut or size != self.size:
            self.reset()
        elif self.entries and self.cut_camera > 0 and camera_jump(self.entries[-1].camera, camera) > self.cut_camera:
            self.reset()
        self.size = size
        history = tuple(reversed(self.entries[-self.window:]))
        used = {e.slot for e in history}
        slot = self._next_slot
        while slot in used:  # never the slot of a frame this one reads
            slot = (slot + 1) % self.slots
        self._next_slot = (slot + 1) % self.slots
        tf = TemporalFrame(frame, frame_offset(frame), slot, self.slots, history, self.tapered)
        self.entries = (self.entries + [Entry(frame, slot, camera)])[-self.window:]
        return tf


def run_order(shot: list[int], write: list[int], window: int, cuts: tuple[int, ...] = ()) -> list[tuple[int, bool]]:
    """The frames a run processes, in the shot's order, each with whether it is written: every frame of
    ``write`` and, before each, the up to ``window`` frames of ``shot`` that precede it within its shot (not
    across a cut: a frame in ``cuts`` starts a shot). The frames read only as history are processed but not
    written - what makes a chunk's first frames identical to a sequential run's."""
    pos = {f: k for k, f in enumerate(shot)}
    cut_set = set(cuts)
    need: set[int] = set()
    wanted = set(write)
    for f in write:
        need.add(f)
        k = pos.get(f)
        if k is None:
            continue
        j = k
        while j > 0 and k - j < window and shot[j] not in cut_set:
            j -= 1
            need.add(shot[j])
    ordered = sorted(need, key=lambda f: (pos.get(f, math.inf), f))
    return [(f, f in wanted) for f in ordered]


class ShotHistory:
    """The one owner of a shot's temporal state: which earlier frames the device's rings hold (:class:`History`),
    when the history starts again (a cut, a missing or failed frame, a camera jump, another frame size, rings
    emptied because the processor bound a new graph) and which frames a run processes in which order
    (:meth:`order`). The sequence runner (:class:`clfx.pipeline.FrameSequence`) holds one; each frame's passes
    receive the :class:`TemporalFrame` that :meth:`next` returns.

    ``cuts``: the frames that start a new shot (a shot analysis's); None: a camera that jumps farther than
    ``auto_exposure.cut_camera`` starts one. ``rings``: the processor's graph generation the rings belong to
    (:attr:`clfx.pipeline.FrameProcessor.loads`)."""

    def __init__(self, settings, cuts: tuple[int, ...] | None = None, rings: int = 0) -> None:
        t = settings.temporal
        self.window = t.frames
        self.cuts = frozenset(cuts or ())
        self.history = History(t.frames, cut_camera=0.0 if cuts is not None else settings.auto_exposure.cut_camera,
                               tapered=t.weights == "tapered")
        self._rings = rings
        self._warned_pose = False

    def order(self, shot: list[int], write: list[int]) -> list[tuple[int, bool]]:
        """The frames to process for writing ``write``, in the shot's order, with the earlier frames each one
        averages (:func:`run_order`, within this shot's cuts)."""
        return run_order(shot, write, self.window, tuple(sorted(self.cuts)))

    def gap(self) -> None:
        """A frame of the shot is missing or failed: the next frame starts a new history."""
        self.history.reset()

    def next(self, frame: int, camera: Camera | None, rings: int) -> TemporalFrame | None:
        """The temporal inputs of ``frame`` (seen by ``camera``; None: nothing to reproject with, so no history)
        for a processor whose rings are of generation ``rings``."""
        if camera is None:
            self.history.reset()  # (the passes that need a camera say so)
            return None
        if camera.world_to_view is None and not self._warned_pose:
            log.warning("temporal accumulation: the camera has no pose (world_to_camera); the shot is taken as "
                        "locked off")
            self._warned_pose = True
        if rings != self._rings:  # the processor bound another graph meanwhile: empty rings
            self.history.reset()
        return self.history.advance(frame, camera, cut=frame in self.cuts)

    def processed(self, rings: int, alone: bool) -> None:
        """After a frame: its processor's rings are of generation ``rings``; ``alone``: the frame was processed
        without its history (into a new graph's rings), so they hold only that frame."""
        if alone:
            self.history.entries = self.history.entries[-1:]
        self._rings = rings
