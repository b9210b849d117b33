"""Image files through OpenImageIO: opening a file within its limits, its parts and channels, its display and data
windows, its header attributes."""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from clfx.errors import InputError, one_line, shown
from clfx.files import check_input_file
from clfx.gbuffer import BY_ROLE
from clfx.limits import ReadLimits

log = logging.getLogger(__name__)

#: the G-buffer roles, in the order they are looked up (clfx.gbuffer)
ROLES = tuple(BY_ROLE)
SKY_DEPTH = np.float32(np.inf)
HALF_MAX = 65504.0


def oiio_error(obj=None) -> str:
    """OpenImageIO's last error text; hostile EXR headers make geterror() raise UnicodeDecodeError."""
    try:
        msg = obj.geterror() if obj is not None else oiio.geterror()
    except UnicodeDecodeError:
        msg = "(error message with undecodable bytes from a malformed header)"
    except Exception as exc:  # noqa: BLE001 - any failure to fetch the message must not hide the error
        msg = f"(no message: {exc})"
    return one_line(msg or "")


# ---------------------------------------------------------------------------------------------------
# files -> channels
# ---------------------------------------------------------------------------------------------------
@dataclass
class Part:
    """One subimage of a file: its name, channels (display-window arrays) and format."""

    name: str
    channels: dict[str, np.ndarray]
    is_float: bool
    covered: np.ndarray | None  # bool (H, W) where the data window covers the display window; None = all
    unassociated: bool = False  # the file stores unassociated alpha (PNG; TIFF marked so): clfx premultiplies
    float32: frozenset[str] = frozenset()  # the channels stored as 32-bit floats (Cryptomatte ids need them)


@dataclass
class ImageFile:
    path: str
    width: int
    height: int
    parts: list[Part]
    role: str | None = None
    attrs: dict = field(default_factory=dict)  # camera-related header attributes (first part that has them)
    #: (data window x, y, width, height) relative to the display window's origin, and the display window
    #: (x, y, width, height), of the first part: what an EXR output keeps
    windows: tuple[tuple[int, int, int, int], tuple[int, int, int, int]] | None = None
    #: pixels the arrays hold beyond the display window on each side (left, top, right, bottom): an overscan
    #: read whole (``read_image_file(..., overscan=True)``); the display window is the rest
    margins: tuple[int, int, int, int] = (0, 0, 0, 0)

    def find(self, names: list[str]) -> tuple[Part, list[np.ndarray]] | None:
        """The first part holding every channel in ``names`` (case-insensitive)."""
        for part in self.parts:
            lower = {k.lower(): k for k in part.channels}
            if all(n.lower() in lower for n in names):
                return part, [part.channels[lower[n.lower()]] for n in names]
        return None

    def channel_names(self) -> list[str]:
        return [n for p in self.parts for n in p.channels]


def read_image_file(path: str | Path, role: str | None = None, limits: ReadLimits | None = None,
                    overscan: bool = False) -> ImageFile:
    """Read every subimage of ``path`` as float32 channels placed in the display window. Every header is read
    first and checked against ``limits`` (default :class:`~clfx.limits.ReadLimits`: the pixel cap and the host's
    memory), so that a size bomb is refused before any pixel buffer is allocated. With ``overscan``, a first part
    whose data window holds the display window and more (an overscan: V-Ray, Arnold, Nuke, Houdini) is read
    whole: the arrays are the data window, :attr:`ImageFile.margins` says how far it reaches beyond the display
    window, and the other parts are placed into it."""
    path = str(path)
    check_input_file(path)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # raw values; clfx premultiplies integer colour itself
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise InputError(f"{shown(path)}: cannot open: {oiio_error() or 'unknown format or unreadable header'}")
    try:
        specs = []
        while inp.seek_subimage(len(specs), 0):
            spec = inp.spec()
            if spec.deep:
                raise InputError(f"{shown(path)}: subimage {len(specs)} is a deep image; flatten it first "
                                 f"(e.g. oiiotool --flatten)")
            specs.append(spec)
        if not specs:
            raise InputError(f"{shown(path)}: no readable subimage: {oiio_error(inp)}")
        width, height = display_size(specs[0])
        (limits or ReadLimits()).check(path, (width, height), [(s.width, s.height, s.nchannels) for s in specs])
        margins = overscan_margins(specs[0]) if overscan else (0, 0, 0, 0)
        left, top, right, bottom = margins
        canvas = (-left, -top, width + left + right, height + top + bottom)  # in display-window coordinates
        parts: list[Part] = []
        attrs: dict = {}
        windows = None
        for sub, spec in enumerate(specs):
            pixels = inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT)
            if pixels is None:
                raise InputError(f"{shown(path)}: cannot read pixels of subimage {sub}: {oiio_error(inp) or 'read failed'}")
            pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
            placed, covered = _place(pixels, spec, canvas)
            name = spec.getattribute("name") or (f"part{sub}" if sub else "")
            chans = {n: placed[..., k] for k, n in enumerate(spec.channelnames)}
            unassociated = spec.alpha_channel >= 0 and spec.get_int_attribute("oiio:UnassociatedAlpha", 0) == 1
            is_float = spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
            formats = list(spec.channelformats) or [spec.format] * spec.nchannels
            if spec.channelformats:
                is_float = all(f.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE) for f in spec.channelformats)
            f32 = frozenset(n for n, f in zip(spec.channelnames, formats) if f.basetype in (oiio.FLOAT, oiio.DOUBLE))
            parts.append(Part(str(name), chans, is_float, covered, unassociated, f32))
            if sub == 0:
                windows = ((spec.x - spec.full_x, spec.y - spec.full_y, spec.width, spec.height),
                           (spec.full_x, spec.full_y, width, height))
            for pv in spec.extra_attribs:
                low = pv.name.lower()
                if (low in _HEADER_CAMERA_ATTRS or low.startswith(_KEPT_PREFIXES)) and pv.name not in attrs:
                    attrs[pv.name] = pv.value
    finally:
        inp.close()
    return ImageFile(path, int(canvas[2]), int(canvas[3]), parts, role, attrs, windows, margins)


def overscan_margins(spec) -> tuple[int, int, int, int]:
    """How far a data window reaches beyond its display window on each side (left, top, right, bottom), when it
    holds all of it and more; (0, 0, 0, 0) otherwise (no overscan, or a data window that leaves part of the
    display window empty)."""
    w, h = display_size(spec)
    x0, y0 = spec.x - spec.full_x, spec.y - spec.full_y
    m = (-x0, -y0, x0 + spec.width - w, y0 + spec.height - h)
    return m if min(m) >= 0 and max(m) > 0 and spec.full_width > 0 else (0, 0, 0, 0)


#: header attributes that describe the camera (compared without case)
_HEADER_CAMERA_ATTRS = {"worldtocamera", "worldtondc", "worldtoscreen", "cameratransform", "camerafov",
                        "cameranearclip", "camerafarclip", "clipnear", "clipfar"}
#: attributes kept by prefix: the Cryptomatte layers, and the ones that name the writer (clfx.camera.header_writer)
_KEPT_PREFIXES = ("cryptomatte/", "vrayinfo/vrayversion", "arnold/version", "nuke/version")


def image_size(path: str | Path) -> tuple[int, int]:
    """The display window size of an image, from its header only."""
    check_input_file(path)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"{shown(path)}: cannot open: {oiio_error() or 'unknown format or unreadable header'}")
    try:
        return display_size(inp.spec())
    finally:
        inp.close()


def header_attributes(path: str | Path) -> dict:
    """The first subimage's header attributes (name -> value), from the header only."""
    check_input_file(path)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"{shown(path)}: cannot open: {oiio_error() or 'unknown format or unreadable header'}")
    try:
        return {a.name: a.value for a in inp.spec().extra_attribs}
    finally:
        inp.close()


def display_size(spec) -> tuple[int, int]:
    """An image's display window size (its data window's when the header gives no display window)."""
    w, h = spec.full_width, spec.full_height
    return (int(w), int(h)) if w > 0 and h > 0 else (int(spec.width), int(spec.height))


def _place(pixels: np.ndarray, spec, canvas: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray | None]:
    """Put the data window into the canvas (x, y, width, height in display-window coordinates: the display window,
    or an overscan's data window); the data window may be smaller, offset or larger."""
    cx, cy, width, height = canvas
    x0, y0 = spec.x - spec.full_x - cx, spec.y - spec.full_y - cy
    if (x0, y0, spec.width, spec.height) == (0, 0, width, height):
        return pixels, None
    out = np.zeros((height, width, pixels.shape[2]), dtype=np.float32)
    covered = np.zeros((height, width), dtype=bool)
    dx0, dy0 = max(x0, 0), max(y0, 0)
    dx1, dy1 = min(x0 + spec.width, width), min(y0 + spec.height, height)
    if dx1 > dx0 and dy1 > dy0:
        out[dy0:dy1, dx0:dx1] = pixels[dy0 - y0:dy1 - y0, dx0 - x0:dx1 - x0]
        covered[dy0:dy1, dx0:dx1] = True
    return out, covered


# ---------------------------------------------------------------------------------------------------
# channels -> roles
# ---------------------------------------------------------------------------------------------------
