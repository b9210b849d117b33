"""Frame sequences: path patterns with a frame token and frame ranges, through ``fileseq`` (the VFX standard).

Patterns: ``beauty.%04d.exr`` (printf, unambiguous), ``beauty.####.exr`` and ``beauty.@@@@.exr``. What ``#``
means depends on the tool that wrote the name: with ``hash_style="nuke"`` (the default, as Nuke and Blender)
each ``#`` is one digit, so ``####`` is 4 digits; with ``hash_style="oiio"`` (oiiotool, fileseq's default) one
``#`` is 4 digits. ``@`` is always one digit. Frame ranges: ``1001-1100``, ``1-100x2`` (step), ``3,4,10-20``,
``7`` (fileseq's FrameSet syntax).
"""
from __future__ import annotations

import functools
import os
import re
from dataclasses import dataclass
from pathlib import Path

import fileseq

from clfx.errors import SettingsError

HASH_STYLES = {"nuke": fileseq.PAD_STYLE_HASH1, "blender": fileseq.PAD_STYLE_HASH1, "oiio": fileseq.PAD_STYLE_HASH4}
_TOKEN = re.compile(r"%0?\d*d|#+|@+|\$F\d*")


def has_frame_token(path: str) -> bool:
    return bool(_TOKEN.search(Path(path).name))


@functools.lru_cache(maxsize=64)
def pattern(text: str, hash_style: str = "nuke") -> "Pattern":
    """The :class:`Pattern` of ``text`` (one per text and style: its parse is kept)."""
    return Pattern(text, hash_style)


@dataclass(frozen=True)
class Pattern:
    """A path with one frame token; ``path(frame)`` gives the file of a frame."""

    text: str
    hash_style: str = "nuke"

    def __post_init__(self) -> None:
        if self.hash_style not in HASH_STYLES:
            raise SettingsError(f"hash style must be one of {', '.join(HASH_STYLES)}; got {self.hash_style!r}")
        if len(_TOKEN.findall(Path(self.text).name)) != 1:
            raise SettingsError(f"{self.text!r}: a sequence pattern needs exactly one frame token in its file name "
                                f"(%04d, ####, @@@@)")

    @functools.cached_property
    def _seq(self) -> fileseq.FileSequence:
        # parsed once: fileseq's parser takes about a millisecond, and a run asks for every frame's path
        return fileseq.FileSequence(self.text, pad_style=HASH_STYLES[self.hash_style], allow_subframes=False)

    def path(self, frame: int) -> str:
        return self._seq.frame(int(frame))

    @property
    def padding(self) -> int:
        return self._seq.zfill()

    def frames_on_disk(self) -> list[int]:
        """The frames whose files exist (for a pattern without --frames)."""
        seq = self._seq
        pad = seq.padding()
        try:
            # "shot.%04d.exr" has the parent ".", which Path turns into the bare pattern "*": fileseq needs "./*"
            folder = os.path.dirname(self.text) or "."
            found = fileseq.findSequencesOnDisk(os.path.join(folder, "*"), pad_style=HASH_STYLES[self.hash_style])
        except fileseq.FileSeqException:
            return []
        frames: set[int] = set()
        for s in found:
            if s.basename() == seq.basename() and s.extension() == seq.extension() and s.frameSet() is not None \
                    and (s.zfill() == seq.zfill() or not pad):
                frames.update(int(f) for f in s.frameSet())
        return sorted(frames)


#: the most frames one run takes (fileseq's own limit on a frame set)
MAX_FRAMES = fileseq.constants.MAX_FRAME_SIZE


def parse_frames(spec: str | int | None) -> list[int]:
    """``"1001-1100x2"``, ``"3,4,10-20"``, ``"7"`` -> the frame numbers, in order, without repeats."""
    if spec is None:
        return []
    try:
        fs = fileseq.FrameSet(str(spec).replace(" ", ""))
    except fileseq.MaxSizeException:
        raise SettingsError(f"--frames {spec!r} selects more than {MAX_FRAMES:,} frames, the most one run takes; "
                            f"split the range into several runs") from None
    except (fileseq.ParseException, ValueError):
        raise SettingsError(f"--frames {spec!r} is not a frame range (e.g. 1001-1100, 1-100x2, 3,4,10-20)") \
            from None
    frames = [int(f) for f in fs]
    if not frames:
        raise SettingsError(f"--frames {spec!r} selects no frames")
    return list(dict.fromkeys(frames))


def frame_set_text(frames: list[int]) -> str:
    """Frame numbers as a compact range: [1, 2, 3, 7] -> "1-3,7"."""
    return str(fileseq.FrameSet(sorted(set(frames))))
