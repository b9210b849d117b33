"""Writing finished frames and layers: checked through a temporary in the target folder, renamed when complete
(see clfx.io for the policies)."""
from __future__ import annotations

import logging
import os
import zlib
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from clfx.errors import ClfxError, InputError, UsageError, shown
from clfx.files import check_input_file, check_name_length, write_through_temporary
from clfx.io.images import display_size, oiio_error

log = logging.getLogger(__name__)


_FORMATS = {".png": (8, 16), ".jpg": (8,), ".jpeg": (8,), ".tif": (8, 16, "half", "float"),
            ".tiff": (8, 16, "half", "float"), ".exr": ("half", "float")}


def default_bits(path: str | Path):
    return _FORMATS.get(Path(path).suffix.lower(), (8,))[0]


def check_output_path(path: str | Path, bits=None, create_folder: bool = False):
    """Validate an output path and bit depth before any work; returns the bit depth to use. With
    ``create_folder`` a missing output folder is fine (it is created before the first write) as long as the
    nearest existing ancestor is a folder."""
    ext = Path(path).suffix.lower()
    if os.path.isdir(path):  # (os.path: a name too long for the system is not a folder, not an error)
        raise UsageError(f"{shown(path)}: is a folder; give an output file inside it (e.g. {Path(path) / 'out.png'}, or "
                         f"{Path(path) / 'out.####.exr'} for a sequence)")
    if ext not in _FORMATS:  # asked for before anything is read: a usage error (exit 2)
        raise UsageError(f"{shown(path)}: unsupported output format {ext or '(no extension)'}; use {', '.join(_FORMATS)}")
    bits = _FORMATS[ext][0] if bits is None else bits
    if isinstance(bits, str) and bits.isdigit():
        bits = int(bits)
    if bits not in _FORMATS[ext]:
        raise UsageError(f"{shown(path)}: {ext} cannot be written with bit depth {bits}; choose {_FORMATS[ext]}")
    check_name_length(path)
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        if not create_folder:
            raise InputError(f"{shown(path)}: output folder {parent} does not exist")
        ancestor = parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise InputError(f"{shown(path)}: cannot create the output folder {parent}: {ancestor} is not a folder")
    return bits


def _write_checked(path: Path, tmp: Path, spec, data: np.ndarray) -> None:
    """Write ``data`` to ``tmp`` (the temporary's target, :class:`clfx.files.Temporary`; its format is
    ``path``'s) with OpenImageIO, checking every step. A step's return value is not enough:
    the PNG writer returns True from a short write and keeps the error text, the TIFF writer returns True from
    ``close()`` after a failed directory write; so an error text after any step fails the write too (except the
    one the TIFF writer leaves after every good file, :data:`_BENIGN`), and the finished temporary must open
    with the size it was given."""
    out = oiio.ImageOutput.create(str(path))  # the writer of the final name's format; it opens the temporary
    if out is None:
        raise InputError(f"{shown(path)}: no writer for this format: {oiio_error()}")
    err_of = lambda: _writer_error(out).replace(str(tmp), str(path))  # noqa: E731 - name the file the user asked for
    closed = False
    try:
        if not out.open(str(tmp), spec):
            raise InputError(f"{shown(path)}: cannot open for writing: {err_of() or 'open failed'}")
        ok = out.write_image(data)
        err = err_of()
        if not ok or err:
            raise InputError(f"{shown(path)}: write failed: {err or 'the writer reported a failure'}")
        closed = True
        ok = out.close()
        err = err_of()
        if not ok or err:
            raise InputError(f"{shown(path)}: write failed when closing the file: {err or 'close failed'}")
    finally:
        if not closed:
            out.close()
    inp = oiio.ImageInput.open(str(tmp))
    if inp is None:
        raise InputError(f"{shown(path)}: write failed: the written file does not open ({oiio_error() or 'no header'})")
    try:
        if (inp.spec().width, inp.spec().height, inp.spec().nchannels) != (spec.width, spec.height, spec.nchannels):
            raise InputError(f"{shown(path)}: write failed: the written file's header does not match the image")
    finally:
        inp.close()
    if path.suffix.lower() == ".png":  # libpng can report success on a full disk: the chunks must be whole
        broken = png_structure_problem(str(tmp))
        if broken:
            raise InputError(f"{shown(path)}: write failed: the written file {broken}")


def png_structure_problem(path: str) -> str | None:
    """What is wrong with the chunk structure of a PNG file (signature, each chunk's length and CRC, up to IEND),
    read without libpng; None when it is whole. A file cut short by a killed writer is found here, before the
    decoder, whose library writes its complaints to the terminal itself."""
    with open(path, "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            return "does not open as an image (not a PNG signature)"
        while True:
            head = f.read(8)
            if len(head) < 8:
                return "is truncated or damaged (ends before its IEND chunk)"
            length, kind = int.from_bytes(head[:4], "big"), head[4:]
            data = f.read(length)
            crc = f.read(4)
            if len(data) < length or len(crc) < 4:
                return f"is truncated or damaged (its {kind.decode('latin-1')!r} chunk is cut short)"
            if zlib.crc32(kind + data) & 0xFFFFFFFF != int.from_bytes(crc, "big"):
                return f"is truncated or damaged (its {kind.decode('latin-1')!r} chunk fails its CRC)"
            if kind == b"IEND":
                return None



#: error texts a writer leaves after a good file (OpenImageIO's TIFF writer, at every close)
_BENIGN = ("failed TIFFWriteCustomDirectory() of the Exif data",)


def _writer_error(out) -> str:
    """A writer's error text, without the benign ones, shortened to its first message (a full disk gives one
    message per failed buffer write)."""
    try:
        text = out.geterror()
    except UnicodeDecodeError:
        return "(error message with undecodable bytes)"
    lines = [ln.strip() for ln in (text or "").splitlines() if ln.strip() and ln.strip() not in _BENIGN]
    if not lines:
        return ""
    return lines[0] + (f" (and {len(lines) - 1} more messages)" if len(lines) > 1 else "")


#: formats whose writer cannot report a failed write: libjpeg ends the whole process on a short write, so a JPEG
#: is written only where the folder has room for it uncompressed (it never grows beyond that) plus this margin
_UNCHECKED_WRITERS = (".jpg", ".jpeg")
_ROOM_MARGIN = 64 << 10


def _check_room_for(path: Path, data: np.ndarray) -> None:
    if path.suffix.lower() not in _UNCHECKED_WRITERS:
        return
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return  # the write itself reports a folder that cannot be asked
    free = st.f_bavail * st.f_frsize
    if free < data.nbytes + _ROOM_MARGIN:
        raise InputError(f"{shown(path)}: not written: the output folder has {free / 2**20:.1f} MiB free; a JPEG of this "
                         f"size needs up to {(data.nbytes + _ROOM_MARGIN) / 2**20:.1f} MiB")


#: formats whose files store associated (premultiplied) alpha; every other format clfx writes stores it
#: unassociated (PNG by its specification; TIFF written with ExtraSamples = unassociated)
ASSOCIATED_FORMATS = (".exr",)


def _data_window_pixels(a: np.ndarray, windows) -> np.ndarray:
    """The data window's pixels from a display-window image (zero where the data window leaves it); an image of
    the data window's own size (an overscan processed whole) is its pixels already."""
    (dx, dy, dw, dh), (_fx, _fy, fw, fh) = windows
    if a.shape[:2] == (dh, dw) and (dw, dh) != (fw, fh):
        return a
    out = np.zeros((dh, dw, a.shape[2]), dtype=a.dtype)
    x0, y0, x1, y1 = max(dx, 0), max(dy, 0), min(dx + dw, fw), min(dy + dh, fh)
    if x1 > x0 and y1 > y0:
        out[y0 - dy:y1 - dy, x0 - dx:x1 - dx] = a[y0:y1, x0:x1]
    return out


def write_image(path: str | Path, rgba: np.ndarray, bits=None, metadata: dict[str, str] | None = None,
                channel_names: tuple[str, ...] | None = None, alpha: str = "associated", windows=None) -> Path:
    """Write (H, W, C) float values atomically. 8/16-bit values are clamped to [0, 1] and rounded.

    ``windows`` (an input's :attr:`ImageFile.windows`: the data window relative to the display window, and the
    display window) makes an EXR keep them: the pixels of the data window are written (those outside the display
    window, an overscan, are empty) and the header says both windows. Other formats have one window and ignore it.

    ``channel_names`` names the channels (e.g. EXR layers ``ssao.Y``, ``bloom.R``); default R, G, B(, A).
    ``alpha`` says how the colour of a 4-channel RGBA array relates to its alpha: ``"associated"``
    (premultiplied, clfx's working form) or ``"unassociated"`` (PostProcess's display output). The file gets its
    format's convention: EXR associated (its specification), PNG and TIFF unassociated; JPEG has no alpha
    and gets the unassociated colour.
    """
    if alpha not in ("associated", "unassociated"):
        raise UsageError(f"alpha must be 'associated' or 'unassociated'; got {alpha!r}")
    path = Path(path)
    bits = check_output_path(path, bits, create_folder=True)  # a missing folder is created by the write itself
    a = np.ascontiguousarray(rgba, dtype=np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[2] == 4 and channel_names is None:
        wants = "associated" if path.suffix.lower() in ASSOCIATED_FORMATS else "unassociated"
        if alpha != wants:
            a = a.copy()  # converted on a copy: the caller's array is never changed
            al = a[..., 3:4]
            if wants == "associated":
                a[..., :3] *= al
            else:  # alpha 0 keeps its colour: nothing to divide
                a[..., :3] = np.where(al > 0, a[..., :3] / np.where(al > 0, al, 1.0), a[..., :3])
    if path.suffix.lower() in (".jpg", ".jpeg") and a.shape[2] == 4:
        a = np.ascontiguousarray(a[..., :3])
    if windows is not None and path.suffix.lower() == ".exr":
        a = _data_window_pixels(a, windows)
    h, w, c = a.shape
    if bits == 8:
        data, fmt = np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8), oiio.UINT8
    elif bits == 16:
        data, fmt = np.round(np.clip(a, 0.0, 1.0) * 65535.0).astype(np.uint16), oiio.UINT16
    elif bits == "half":
        with np.errstate(over="ignore"):  # beyond 65504 is inf in half, as IEEE says (e.g. a sky depth of 1e10)
            data, fmt = a.astype(np.float16), oiio.HALF
    else:
        data, fmt = a, oiio.FLOAT
    spec = oiio.ImageSpec(w, h, c, fmt)
    if windows is not None and path.suffix.lower() == ".exr":
        (dx, dy, _dw, _dh), (fx, fy, fw, fh) = windows
        spec.x, spec.y, spec.full_x, spec.full_y, spec.full_width, spec.full_height = fx + dx, fy + dy, fx, fy, fw, fh
    if channel_names is not None:
        if len(channel_names) != c:
            raise UsageError(f"{len(channel_names)} channel names for {c} channels")
        spec.channelnames = tuple(channel_names)
    else:
        spec.channelnames = ("R", "G", "B", "A")[:c] if c in (3, 4) else tuple(f"C{i}" for i in range(c))
        if c == 4:
            spec.alpha_channel = 3
    spec.attribute("oiio:UnassociatedAlpha", 1)  # write the values as given; no un-premultiply by OIIO
    for k, v in (metadata or {}).items():
        if isinstance(v, (tuple, list)) and v and all(isinstance(x, float) for x in v):
            spec.attribute(k, oiio.TypeDesc(f"float[{len(v)}]"), tuple(v))  # e.g. EXR chromaticities
        else:
            spec.attribute(k, str(v))
    _check_room_for(path, data)
    return write_through_temporary(path, lambda tmp: _write_checked(path, tmp, spec, data))


# ---------------------------------------------------------------------------------------------------
# inspection
# ---------------------------------------------------------------------------------------------------
CAMERA_ATTRS = ("worldtocamera", "worldtondc", "worldtoscreen", "camerafov", "cameraFov", "cameraTransform",
                 "cameraNearClip", "cameraFarClip", "camera", "FramesPerSecond")


def write_layers(path: str | Path, layers: dict[str, np.ndarray], bits="half",
                 metadata: dict[str, str] | None = None) -> Path:
    """Write named images as the layers of one EXR (``ssao.Y``, ``bloom.R/G/B/A``...), atomically. Layers
    smaller than the largest (half-resolution buffers) are resampled bilinearly to its size."""
    if Path(path).suffix.lower() != ".exr":
        raise InputError(f"{shown(path)}: layered AOVs need an .exr file")
    h = max(a.shape[0] for a in layers.values())
    w = max(a.shape[1] for a in layers.values())
    chans, names = [], []
    for name, a in layers.items():
        a = np.asarray(a, np.float32)
        if a.ndim == 2:
            a = a[..., None]
        if a.shape[:2] != (h, w):
            a = resize_bilinear(a, w, h)
        c = a.shape[2]
        suffixes = {1: ("Y",), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}.get(c, tuple(str(i) for i in range(c)))
        for k, sfx in enumerate(suffixes):
            chans.append(a[..., k])
            names.append(f"{name}.{sfx}")
    return write_image(path, np.stack(chans, axis=-1), bits, metadata, channel_names=tuple(names))


def resize_bilinear(a: np.ndarray, w: int, h: int) -> np.ndarray:
    sh, sw = a.shape[:2]
    xs = np.clip((np.arange(w) + 0.5) * sw / w - 0.5, 0, sw - 1)
    ys = np.clip((np.arange(h) + 0.5) * sh / h - 0.5, 0, sh - 1)
    x0, y0 = np.floor(xs).astype(int), np.floor(ys).astype(int)
    x1, y1 = np.minimum(x0 + 1, sw - 1), np.minimum(y0 + 1, sh - 1)
    fx, fy = (xs - x0)[None, :, None], (ys - y0)[:, None, None]
    top = a[y0][:, x0] * (1 - fx) + a[y0][:, x1] * fx
    bot = a[y1][:, x0] * (1 - fx) + a[y1][:, x1] * fx
    return (top * (1 - fy) + bot * fy).astype(np.float32)


def output_problem(path: str, expected_size: tuple[int, int] | None = None) -> str | None:
    """None when ``path`` is a complete image (``--skip-existing``'s "done"); else what is wrong with it."""
    try:
        check_input_file(path, "output")
    except ClfxError as exc:
        return str(exc).split(": ", 1)[-1]
    if os.path.getsize(path) == 0:
        return "is empty (0 bytes)"
    if path.lower().endswith(".png"):
        broken = png_structure_problem(path)
        if broken:  # libpng would print its own "libpng error: ..." line to stderr on such a file
            return broken
    inp = oiio.ImageInput.open(path)
    if inp is None:
        return f"does not open as an image ({oiio_error() or 'unreadable header'})"
    try:
        size = display_size(inp.spec())
        if expected_size is not None and tuple(size) != tuple(expected_size):
            return f"is {size[0]}x{size[1]}, not the input's {expected_size[0]}x{expected_size[1]}"
        sub = 0
        while inp.seek_subimage(sub, 0):
            if inp.read_image(sub, 0, 0, inp.spec().nchannels, oiio.FLOAT) is None:
                return f"is truncated or damaged ({oiio_error(inp) or 'its pixels do not read'})"
            sub += 1
    finally:
        inp.close()
    return None
