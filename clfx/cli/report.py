"""What a run shows while it goes: a progress bar on a terminal, a line per frame otherwise, skipped frames as
one line of ranges, ``--json`` lines on stdout, and the run's last line (:func:`run_summary`)."""
from __future__ import annotations

import logging
import os
import sys
import time

import click
from tqdm import tqdm

from clfx.sequence import frame_set_text

log = logging.getLogger("clfx")


def stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _progress_bar(n: int, json_lines: bool):
    """A tqdm bar on stderr for a run of several frames on a terminal at INFO (None otherwise)."""
    if not (stderr_is_tty() and not json_lines and n > 1 and log.getEffectiveLevel() <= logging.INFO):
        return None

    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except OSError:
        size = os.terminal_size((0, 0))
    # a terminal that reports no size (a pty without one, some CI log viewers) would hide the bar
    return tqdm(total=n, unit="frame", file=sys.stderr, ncols=size.columns if size.columns >= 40 else 100,
                nrows=size.lines if size.lines >= 2 else 24)


class RunReporter:
    """The ``on_result`` of a run (called once a frame finishes); :meth:`close` when the run ends."""

    def __init__(self, n_frames: int, json_lines: bool) -> None:
        self.n, self.json_lines = n_frames, json_lines
        self.bar = _progress_bar(n_frames, json_lines)
        self.skipped: list = []  # logged as one line of ranges, every 10 s at most and at the end
        self.last_flush = time.monotonic()

    def flush_skipped(self) -> None:
        self.last_flush = time.monotonic()
        skipped = self.skipped
        if len(skipped) == 1:
            log.warning("frame %d skipped: %s", skipped[0].frame, skipped[0].error)
        elif skipped:
            log.warning("%d frames skipped (%s): missing input, e.g. %s", len(skipped),
                        frame_set_text([r.frame for r in skipped]), skipped[0].error)
        skipped.clear()

    def __call__(self, r) -> None:
        if self.json_lines:
            click.echo(r.to_json())
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"frame {r.frame} {r.status}")
        if r.status == "skipped":
            self.skipped.append(r)
            if time.monotonic() - self.last_flush > 10.0:
                self.flush_skipped()
        elif r.status == "failed":
            if self.n > 1:  # a single frame's error is the run's one-line error
                log.error("frame %d failed: %s", r.frame, r.error)
        elif self.bar is None:
            log.info("frame %d %s -> %s%s", r.frame, r.status, r.output,
                     f" ({r.device}, {r.process_ms:.1f} ms)" if r.status == "ok" else "")

    def close(self) -> None:
        self.flush_skipped()
        if self.bar is not None:
            self.bar.close()


def run_summary(report) -> str:
    """The last line of a run: frames by outcome and the time ("1 frame", "24 frames"; fps only when a frame was
    written and the run took measurable time)."""
    untried = getattr(report, "untried", 0)
    n = len(report.results) + untried
    parts = [f"{report.count(status)} {words}" for status, words in
             (("ok", "written"), ("exists", "already there"), ("skipped", "skipped"), ("failed", "failed"))]
    if untried:
        parts.append(f"{untried} not tried (the run stops at a failure; --keep-going goes on)")
    if getattr(report, "sheet_error", None):
        parts.append("the contact sheet not written")
    rate = f" ({report.fps:.2f} fps)" if report.count("ok") and report.seconds >= 0.005 else ""
    return f"{n} frame{'' if n == 1 else 's'}: {', '.join(parts)} in {report.seconds:.2f} s{rate}"
