"""Reading G-buffers and writing finished frames through OpenImageIO.

Reading (:func:`read_frame`): one or several files; every subimage (EXR part) is walked and channels are
found by name (Blender's ``ViewLayer.Combined.R``, ``ViewLayer.Depth.Z``, ``ViewLayer.Normal.X``; plain
``R G B A Z``; ``N.X``; ``normals.X``...). A file can be tagged with a role, ``depth=z.exr``, to take its
channels for that role. Pixel data covers the *data window*; it is placed into the *display window*
(outside the data window: colour 0, depth sky, normals 0, mask 0).

Policies (documented in docs/processing.md):

* colour from 8/16-bit integer files (PNG, JPEG, TIFF) is sRGB-encoded and decoded to linear; float files are
  scene-linear. Alpha: clfx works on associated (premultiplied) colour. A file that stores unassociated alpha
  (PNG always, by its specification; a TIFF whose ExtraSamples say so) is premultiplied after decoding; EXR
  is associated by its specification and read as it is. Writing, each format gets its own convention (EXR
  associated; PNG and TIFF unassociated, marked so in the TIFF; JPEG has no alpha). Normals from integer files are decoded as ``2 v - 1``. Depth must be a float channel.
* non-finite colour (NaN/Inf) is an error by default (``nonfinite="error"``); ``"repair"`` replaces NaN and
  -Inf with 0 and +Inf with 65504 and logs how many pixels it changed. Non-finite depth or normals mean sky.
* reflectivity (SSR mix, 1 channel, clamped to [0, 1]): a ``reflectivity``/``refl`` channel as it is, or a
  ``roughness`` channel as ``1 - roughness``. albedo (multiplies SSGI light): Blender's ``*.DiffCol``, or
  ``albedo``/``diffuse_albedo``/``basecolor`` RGB layers.
* normals: ``normals_space="auto"`` treats Blender's ``*.Normal`` and Arnold's ``N`` as world space (rotated
  into view space with the camera's world-to-camera matrix) and any other normal channel as view space.

Writing (:func:`write_image`): PNG/TIFF 8/16-bit, JPEG 8-bit, TIFF/EXR half or float. The file is written
under a temporary name in the target folder and renamed when complete, so a failed run never leaves a
truncated file under the final name and never overwrites a good one with partial data. Every step is checked
(OpenImageIO's return values *and* its error text; the temporary must open with the right size), the data is
synced before the rename and the folder after it; a failed write removes its temporary and raises
:class:`InputError`. JPEG is the exception: libjpeg ends the process on a short write, so a JPEG is written only
where the folder has room for it uncompressed.
"""
from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from clfx.camera import CAMERA_WAYS, Camera, header_writer
from clfx.errors import InputError, UsageError, did_you_mean, one_line, printable, shown
from clfx.files import check_input_file, check_name_length, write_through_temporary
from clfx.gbuffer import BY_ROLE, MOTION_CONVENTIONS, ROLE_ALIASES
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

    def find(self, names: list[str]) -> tuple[Part, list[np.ndarray]] | None:
        """The first part holding every channel in ``names`` (case-insensitive)."""
        for part in self.parts:
            lower = {k.lower(): k for k in part.channels}
            if all(n.lower() in lower for n in names):
                return part, [part.channels[lower[n.lower()]] for n in names]
        return None

    def channel_names(self) -> list[str]:
        return [n for p in self.parts for n in p.channels]


def read_image_file(path: str | Path, role: str | None = None, limits: ReadLimits | None = None) -> ImageFile:
    """Read every subimage of ``path`` as float32 channels placed in the display window. Every header is read
    first and checked against ``limits`` (default :class:`~clfx.limits.ReadLimits`: the pixel cap and the host's
    memory), so that a size bomb is refused before any pixel buffer is allocated."""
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
        parts: list[Part] = []
        attrs: dict = {}
        windows = None
        for sub, spec in enumerate(specs):
            pixels = inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT)
            if pixels is None:
                raise InputError(f"{shown(path)}: cannot read pixels of subimage {sub}: {oiio_error(inp) or 'read failed'}")
            pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
            placed, covered = _place(pixels, spec, width, height)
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
    return ImageFile(path, int(width), int(height), parts, role, attrs, windows)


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


def _place(pixels: np.ndarray, spec, width: int, height: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Put the data window into the display window (which may be smaller, offset or larger)."""
    x0, y0 = spec.x - spec.full_x, spec.y - spec.full_y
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
def _layer_names(f: ImageFile, pattern: str) -> list[str]:
    """Layer prefixes (``ViewLayer.Combined``) of channels whose last component matches ``pattern``."""
    seen = []
    for n in f.channel_names():
        if "." in n:
            prefix, last = n.rsplit(".", 1)
            if re.fullmatch(pattern, last, re.IGNORECASE) and prefix not in seen:
                seen.append(prefix)
    return seen


def _color_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "RGBA"], [f"{override}.{c}" for c in "RGB"],
                [f"{override}.{c}" for c in ("red", "green", "blue", "alpha")],
                [f"{override}.{c}" for c in ("red", "green", "blue")]]
    cands = [list("RGBA"), list("RGB")]
    for layer in _layer_names(f, "R"):
        if re.search(r"combined|beauty|rgba|color|colour", layer, re.IGNORECASE):
            cands += [[f"{layer}.{c}" for c in "RGBA"], [f"{layer}.{c}" for c in "RGB"]]
    if f.role == "color":
        cands += [["Y"], ["Y", "A"]]
    # no beauty at all: a Cryptomatte layer's preview colour (read_frame says so in a warning)
    for layer in sorted({str(v) for k, v in f.attrs.items() if str(k).lower().endswith("/name")
                         and str(k).lower().startswith("cryptomatte/")}):
        cands += [[f"{layer}.{c}" for c in "RGB"], [f"{layer}.{c}" for c in ("red", "green", "blue")]]
    return cands


def _depth_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.Z"], [f"{override}.V"]]
    cands = [["Z"], ["depth.Z"], ["depth"], ["Depth"], ["Depth.Z"]]
    cands += [[f"{layer}.Z"] for layer in _layer_names(f, "Z") if re.search(r"depth", layer, re.IGNORECASE)]
    if f.role == "depth":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _normal_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "XYZ"], [f"{override}.{c}" for c in "xyz"],
                [f"{override}.{c}" for c in "RGB"]]
    cands = [["N.X", "N.Y", "N.Z"], ["N.x", "N.y", "N.z"], ["normals.X", "normals.Y", "normals.Z"],
             ["normal.X", "normal.Y", "normal.Z"], ["Normal.X", "Normal.Y", "Normal.Z"]]
    cands += [[f"{layer}.{c}" for c in "XYZ"] for layer in _layer_names(f, "X")
              if re.search(r"normal", layer, re.IGNORECASE)]
    if f.role == "normals":
        cands += [list("RGB"), list("XYZ")]
    return cands


def _mask_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.R"], [f"{override}.Y"], [f"{override}.A"]]
    cands = [["mask"], ["selection"], ["selection_mask"], ["mask.R"], ["mask.Y"]]
    if f.role == "mask":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _reflectivity_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.R"], [f"{override}.Y"], [f"{override}.V"]]
    cands = [[n] for n in ("reflectivity", "Reflectivity", "refl", "roughness", "Roughness")]
    cands += [[n] for n in f.channel_names() if re.search(r"\.(reflectivity|roughness)(\.[RVY])?$", n, re.IGNORECASE)]
    if f.role == "reflectivity":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _albedo_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "RGB"]]
    cands = [[f"{layer}.{c}" for c in "RGB"] for layer in _layer_names(f, "R")
             if re.search(r"(^|\.)(diffcol|albedo|diffuse_albedo|basecolor|base_color)$", layer, re.IGNORECASE)]
    if f.role == "albedo":
        cands += [list("RGB")]
    return cands


def _ids_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.X"], [f"{override}.R"], [f"{override}.V"]]
    cands = [[n] for n in ("object_id", "ObjectID", "id", "IndexOB", "objectId")]
    cands += [[n] for n in f.channel_names() if re.search(r"\.(IndexOB|IndexMA|object_?id)(\.[XRV])?$", n, re.IGNORECASE)]
    if f.role == "ids":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _motion_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    """Blender's Vector pass (``*.Vector.X/Y``), Arnold's ``motionvector`` AOV (``.R/G`` or ``.X/Y``), or the
    two first channels of a file given as ``motion=``."""
    if override:
        return [[f"{override}.{a}", f"{override}.{b}"] for a, b in ("XY", "RG", "xy", "UV")]
    cands = [[f"{layer}.X", f"{layer}.Y"] for layer in _layer_names(f, "X")
             if re.search(r"(^|\.)vector$", layer, re.IGNORECASE)]
    for layer in ("motionvector", "motion_vector", "MotionVector", "motion"):
        cands += [[f"{layer}.{a}", f"{layer}.{b}"] for a, b in ("RG", "XY", "xy")]
    if f.role == "motion":
        cands += [["R", "G"], ["X", "Y"], ["u", "v"]] + ([f.channel_names()[:2]] if len(f.channel_names()) >= 2 else [])
    return cands


_CANDIDATES = {"motion": _motion_candidates, "ids": _ids_candidates, "color": _color_candidates, "depth": _depth_candidates, "normals": _normal_candidates,
               "mask": _mask_candidates, "reflectivity": _reflectivity_candidates, "albedo": _albedo_candidates}


@dataclass
class Frame:
    """One frame's G-buffer in clfx conventions (float32, display window, view-space normals)."""

    width: int
    height: int
    color: np.ndarray  # (H, W, 4) scene-linear, premultiplied
    depth: np.ndarray | None = None  # (H, W) linear view depth; sky = inf
    normals: np.ndarray | None = None  # (H, W, 3) view space; sky = 0
    mask: np.ndarray | None = None  # (H, W) 0/1
    reflectivity: np.ndarray | None = None  # (H, W) in [0, 1]
    albedo: np.ndarray | None = None  # (H, W, 3)
    ids: np.ndarray | None = None  # (H, W) object ids as floats
    motion: np.ndarray | None = None  # (H, W, 2) pixels from the previous frame's position, x right, y down
    camera: Camera | None = None
    sources: dict[str, str] = field(default_factory=dict)
    windows: tuple | None = None  # the colour file's (data window, display window): ImageFile.windows
    cryptomatte: np.ndarray | None = None  # (ranks, H, W, 4) float32 (id, coverage, id, coverage) of --matte
    matte: dict[str, int] = field(default_factory=dict)  # the selected names and their ids
    crypto_layer: Any = None  # the clfx.cryptomatte.CryptoLayer the ranks come from

    def graph_inputs(self) -> dict[str, np.ndarray]:
        """The frame's channels under their graph input names (``mask`` -> ``selection_mask``...); with a
        Cryptomatte selection, ``cryptomatte`` (the ranks stacked: (ranks * H, W, 4)) and ``cryptomatte_ids``
        (the selected ids' bits, uint32) for :class:`clfx.passes.cryptomatte.CryptomattePass`."""
        out = {r.resource: getattr(self, r.role) for r in BY_ROLE.values() if getattr(self, r.role) is not None}
        if self.cryptomatte is not None:
            n, h, w, _c = self.cryptomatte.shape
            out["cryptomatte"] = self.cryptomatte.reshape(n * h, w, 4)
            out["cryptomatte_ids"] = np.array(sorted(self.matte.values()), dtype=np.uint32)
        return out


def read_environment(path: str | Path, nonfinite: str = "error") -> np.ndarray:
    """An environment map for SSR's fallback: the colour of a lat-long image (H, W, 4 float32, scene-linear;
    world +Y up, u = 0.5 looks down -Z; see clfx_view.h), read by the same rules as a frame's colour."""
    env = read_frame([f"color={path}"], nonfinite=nonfinite).color
    h, w = env.shape[:2]
    if w < 2 or h < 1:
        raise InputError(f"{shown(path)}: an environment map needs at least 2x1 pixels; it is {w}x{h}")
    if abs(w - 2 * h) > max(2, h // 8):
        log.warning("%s: %dx%d is not a 2:1 lat-long map; it is read as one anyway", path, w, h)
    return env


def parse_input_spec(spec: str) -> tuple[str | None, str]:
    """``"depth=z.exr"`` -> ("depth", "z.exr"); a plain path has no role. ``word=path`` with a word that is
    not a role (``colr=beauty.exr``), where no file of that whole name exists, is a UsageError that lists the
    roles: a mistyped role, not a file name."""
    tags = "|".join(list(BY_ROLE) + list(ROLE_ALIASES))
    m = re.match(rf"^({tags})=(.+)$", spec)
    if m:
        return ROLE_ALIASES.get(m.group(1), m.group(1)), m.group(2)
    m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)=(.+)$", spec)
    if m and not os.path.lexists(spec):
        roles = list(BY_ROLE) + list(ROLE_ALIASES)
        raise UsageError(f"{spec!r}: {m.group(1)!r} is not an input role{did_you_mean(m.group(1), roles)}; the roles "
                         f"are {', '.join(BY_ROLE)} (ROLE=FILE), or give a file name alone")
    return None, spec


def check_roles(specs: list[str]) -> None:
    """UsageError when a role is given to two files (``color=A.exr color=B.exr``): which one to use is not
    for clfx to guess."""
    seen: dict[str, str] = {}
    for spec in specs:
        role, p = parse_input_spec(str(spec))
        if role is None:
            continue
        if role in seen:
            raise UsageError(f"the role {role} is given twice ({role}={seen[role]} and {role}={p}); give each role once")
        seen[role] = p


def _crypto_names(f: ImageFile) -> set[str]:
    return {str(v) for k, v in f.attrs.items() if str(k).lower().startswith("cryptomatte/")
            and str(k).lower().endswith("/name")}


def _read_matte(frame: Frame, files: list[ImageFile], matte: tuple[str, ...], layer_name: str | None) -> None:
    """The Cryptomatte ranks of the layer that ``matte`` selects in, and the selected names' ids."""
    from clfx import cryptomatte as cm

    layer, ranks, f = read_cryptomatte(files, layer_name)
    frame.matte = cm.select(layer, matte)
    frame.cryptomatte, frame.crypto_layer = ranks, layer
    frame.sources["matte"] = (f"{f.path}: {layer.name} ({len(layer.ranks)} ranks), "
                              f"{len(frame.matte)} names: {', '.join(sorted(frame.matte))[:200]}")


def read_cryptomatte(files: list[ImageFile], layer_name: str | None = None, where: str = "--matte"):
    """(layer, ranks (n, H, W, 4) float32, the file) of the Cryptomatte layer ``layer_name`` (default: the first)
    of ``files``; a CryptomatteError naming the layer when it cannot be decoded."""
    from clfx import cryptomatte as cm

    layers = [(f, lay) for f in files for lay in cm.layers_from_header(f.attrs, f.channel_names(), f.path)]
    layer = cm.find_layer([lay for _f, lay in layers], layer_name, where)
    layer.check(need_manifest=False)
    f = next(f for f, lay in layers if lay is layer)
    planes = []
    for chans in layer.ranks:
        part, arrays = f.find(list(chans))
        short = [c for c in chans if c not in part.float32]
        if short:
            raise cm.CryptomatteError(f"{layer.where}: rank channel {short[0]} is not stored as 32-bit float, so its "
                                      f"ids are not exact (a Cryptomatte writer stores float32)")
        planes.append(np.stack(arrays, axis=-1))
    ranks = np.ascontiguousarray(np.stack(planes), dtype=np.float32)
    cm.check_ranks(layer, ranks)
    return layer, ranks, f


def _header_camera(files: list[ImageFile], w: int, h: int, needed: bool) -> Camera | None:
    """The camera of the first header that has one, by its writer's convention (said at -v)."""
    for f in files:
        if not f.attrs:
            continue
        try:
            camera = Camera.from_header(f.attrs, w, h, f"{f.path} header")
        except InputError as exc:
            if needed:
                raise InputError(f"{exc}; or {CAMERA_WAYS} instead") from None
            log.warning("%s; its camera is not used (no enabled pass needs one)", exc)
            return None
        if camera is not None:
            log.info("camera from the header of %s (%s)", f.path, camera.header_convention)
            return camera
    return None


def read_frame(paths: list[str] | str, *, color: str | None = None, depth: str | None = None,
               normals: str | None = None, mask: str | None = None, reflectivity: str | None = None,
               albedo: str | None = None, ids: str | None = None, motion: str | None = None,
               motion_convention: str | None = None, normals_space: str = "auto",
               camera: Camera | None = None, nonfinite: str = "error", require: tuple[str, ...] = ("color",),
               depth_meaning: str = "axial", camera_from_header: bool = False, camera_needed: bool = True,
               limits: ReadLimits | None = None, matte: tuple[str, ...] = (), matte_layer: str | None = None,
               require_why: dict[str, str] | None = None) -> Frame:
    """Read a frame's G-buffer from one or several files (see the module docstring for the rules).

    ``color``/``depth``/``normals``/``mask``/``reflectivity``/``albedo`` override the channel (or layer) name
    of a role;
    ``require`` lists roles that must be found (a missing one is an :class:`InputError`).
    ``depth_meaning`` (axial, distance, inverse; :func:`clfx.presets.convert_depth`) says what the depth
    channel holds; with ``camera_from_header`` and no ``camera``, the camera comes from the first file whose
    header has one (:meth:`Camera.from_header`); a header camera that cannot be read is an error when
    ``camera_needed`` (a pass places pixels in view space), else one warning and the frame goes on without it; ``matte`` names Cryptomatte objects (``matte_layer``: the layer, default the first) whose summed
    coverage becomes the frame's selection mask (:mod:`clfx.cryptomatte`). ``limits`` (:class:`~clfx.limits.ReadLimits`) is what each file's
    header may declare.
    """
    if isinstance(paths, (str, Path)):
        paths = [str(paths)]
    if not paths:
        raise InputError("no input files given")
    if nonfinite not in ("error", "repair"):
        raise InputError(f"nonfinite policy must be 'error' or 'repair', got {nonfinite!r}")
    check_roles(paths)
    files = []
    for spec in paths:
        role, p = parse_input_spec(str(spec))
        files.append(read_image_file(p, role, limits))
    w, h = files[0].width, files[0].height
    for f in files[1:]:
        if (f.width, f.height) != (w, h):
            raise InputError(
                f"input sizes differ: {files[0].path} is {w}x{h} but {f.path} is {f.width}x{f.height}"
            )
    if camera is None and camera_from_header:
        camera = _header_camera(files, w, h, camera_needed)
    overrides = {"color": color, "depth": depth, "normals": normals, "mask": mask, "reflectivity": reflectivity,
                 "albedo": albedo, "ids": ids, "motion": motion}
    found: dict[str, tuple[ImageFile, Part, list[str], list[np.ndarray]]] = {}
    for r in ROLES:
        ordered = [f for f in files if f.role == r] + [f for f in files if f.role is None]
        for f in ordered:
            for names in _CANDIDATES[r](f, overrides[r]):
                hit = f.find(names)
                if hit:
                    found[r] = (f, hit[0], names, hit[1])
                    break
            if r in found:
                break
        if r not in found and (r in require or overrides[r]):
            avail = "; ".join(f"{f.path}: {', '.join(f.channel_names())}" for f in files)
            what = f"channel {overrides[r]!r} found for {r}" if overrides[r] else f"{r} channel found"
            fix = f" ({BY_ROLE[r].give})" if r in BY_ROLE else ""  # the way out, e.g. --reconstruct-normals
            why = f"; the chain needs it for {require_why[r]}" if r in (require_why or {}) else ""
            tagged = [f"{f.path} is tagged {f.role}=" for f in files if f.role is not None and f.role != r]
            only = (f" ({'; '.join(tagged)}: a tagged file gives only its own role)") if tagged else ""
            raise InputError(f"no {what}{fix}{why}{only}; channels available: {avail}")

    f, part, names, chans = found["color"]
    rgba = np.ones((h, w, 4), dtype=np.float32)
    if len(chans) <= 2:  # Y or Y, A
        rgba[..., :3] = chans[0][..., None]
        if len(chans) == 2:
            rgba[..., 3] = chans[1]
    else:
        for k, c in enumerate(chans):
            rgba[..., k] = c
    if not part.is_float:  # 8/16-bit files hold sRGB-encoded colour
        rgba[..., :3] = srgb_decode(rgba[..., :3])
    if part.unassociated and len(chans) in (2, 4):  # PNG, unassociated TIFF: premultiply (after decoding)
        rgba[..., :3] *= rgba[..., 3:4]
    if part.covered is not None:
        rgba[~part.covered] = 0.0
    rgba = _check_finite(rgba, f"{f.path} colour ({', '.join(names)})", nonfinite)
    frame = Frame(w, h, rgba, camera=camera, windows=f.windows)
    frame.sources["color"] = f"{f.path}: {', '.join(names)}"
    if color is None and names[0].split(".")[0] in _crypto_names(f) and len(names) == 3:
        log.warning("%s: no colour channel; the Cryptomatte preview %s is the colour", f.path,
                    ", ".join(names))
    if matte:
        if mask or any(f.role == "mask" for f in files):
            raise UsageError("give --matte or a mask (--mask, mask=FILE), not both: the matte is the selection mask")
        _read_matte(frame, files, matte, matte_layer)

    if "depth" in found:
        f, part, names, chans = found["depth"]
        if not part.is_float:
            raise InputError(f"{f.path}: depth channel {names[0]} is stored as integers; depth needs a float channel")
        from clfx.presets import convert_depth

        d = convert_depth(chans[0].astype(np.float32, copy=True), depth_meaning, camera, f"{f.path} {names[0]}")
        d[~np.isfinite(d) | (d <= 0)] = SKY_DEPTH
        if part.covered is not None:
            d[~part.covered] = SKY_DEPTH
        frame.depth = d
        frame.sources["depth"] = f"{f.path}: {names[0]}" + ("" if depth_meaning == "axial" else f" ({depth_meaning})")

    if "normals" in found:
        f, part, names, chans = found["normals"]
        n = np.stack(chans[:3], axis=-1).astype(np.float32)
        if not part.is_float:
            n = 2.0 * n - 1.0
        n[~np.all(np.isfinite(n), axis=-1)] = 0.0
        if part.covered is not None:
            n[~part.covered] = 0.0
        space = normals_space
        if space == "auto":
            layer = names[0].rsplit(".", 1)[0]
            # Blender's view-layer Normal pass and Arnold's N are world space; V-Ray's normals element is in its
            # camera space (x right, y down, z forward: clfx.camera.HEADER_WRITERS); others are view space
            if header_writer(f.attrs).name == "vray" and layer.lower() == "normals":
                n = n * np.asarray(header_writer(f.attrs).view_flip, np.float32)
                space = "V-Ray camera"
            else:
                space = "world" if layer == "N" or layer.endswith(".Normal") else "view"
        if space == "world" and camera is None and "normals" not in require:
            log.warning("%s: world-space normals skipped: no camera with a world-to-camera matrix "
                        "(give --camera cam.json); no enabled pass needs normals", f.path)
            space = "skipped"
        elif space == "world":
            if camera is None:
                raise InputError(
                    f"{f.path}: normals {names[0][:-2]} are world-space and need the camera's world-to-camera "
                    f"matrix: give --camera cam.json, or --normals-space view if they are already view-space"
                )
            n = camera.normals_to_view(n)
        elif space not in ("view", "skipped", "V-Ray camera"):
            raise InputError(f"normals space must be auto, view or world; got {normals_space!r}")
        if space != "skipped":
            frame.normals = n
            frame.sources["normals"] = f"{f.path}: {', '.join(names)} ({space} space)"

    if "mask" in found:
        f, part, names, chans = found["mask"]
        m = np.where(np.isfinite(chans[0]) & (chans[0] > 0.5), 1.0, 0.0).astype(np.float32)
        frame.mask = m
        frame.sources["mask"] = f"{f.path}: {names[0]}"

    if "reflectivity" in found:
        f, part, names, chans = found["reflectivity"]
        v = np.nan_to_num(chans[0].astype(np.float32), nan=0.0, posinf=1.0, neginf=0.0)
        rough = bool(re.search(r"roughness", names[0], re.IGNORECASE))
        frame.reflectivity = np.clip(1.0 - v if rough else v, 0.0, 1.0).astype(np.float32)
        frame.sources["reflectivity"] = f"{f.path}: {names[0]}{' (1 - roughness)' if rough else ''}"

    if "albedo" in found:
        f, part, names, chans = found["albedo"]
        a = np.stack(chans[:3], axis=-1).astype(np.float32)
        if not part.is_float:
            a = srgb_decode(a)
        frame.albedo = np.clip(np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=0.0), 0.0, None)
        frame.sources["albedo"] = f"{f.path}: {', '.join(names)}"

    if "ids" in found:
        f, part, names, chans = found["ids"]
        frame.ids = np.nan_to_num(chans[0].astype(np.float32), nan=-1.0)
        frame.sources["ids"] = f"{f.path}: {names[0]}"

    if "motion" in found:
        f, part, names, chans = found["motion"]
        conv = motion_convention or "y-up"  # Blender's Vector and Arnold's motionvector alike (docs/processing.md)
        if conv not in MOTION_CONVENTIONS:
            raise InputError(f"motion convention must be one of {', '.join(MOTION_CONVENTIONS)}; got {conv!r}")
        mx = np.nan_to_num(chans[0].astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        my = np.nan_to_num(chans[1].astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        frame.motion = np.stack([mx, -my if conv == "y-up" else my], axis=-1)
        frame.sources["motion"] = f"{f.path}: {', '.join(names)} ({conv})"
    for r, src in frame.sources.items():
        log.debug("%s <- %s", r, src)
    return frame


def _check_finite(a: np.ndarray, what: str, policy: str) -> np.ndarray:
    bad = ~np.isfinite(a)
    count = int(np.count_nonzero(np.any(bad, axis=-1)))
    if not count:
        return a
    if policy == "error":
        raise InputError(
            f"{what} has {count} pixel(s) with NaN or Inf; repair them with --nonfinite repair "
            f"(NaN and -Inf become 0, +Inf becomes {HALF_MAX:g})"
        )
    log.warning("%s: repaired %d pixel(s) with NaN or Inf", what, count)
    a = a.copy()
    a[np.isnan(a)] = 0.0
    a[np.isneginf(a)] = 0.0
    a[np.isposinf(a)] = HALF_MAX
    return a


def srgb_decode(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


# ---------------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------------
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
    import zlib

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
    """The data window's pixels from a display-window image (zero where the data window leaves it)."""
    (dx, dy, dw, dh), (_fx, _fy, fw, fh) = windows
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
_CAMERA_ATTRS = ("worldtocamera", "worldtondc", "worldtoscreen", "camerafov", "cameraFov", "cameraTransform",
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


def describe_file(path: str | Path) -> str:
    """What ``clfx info`` prints: parts, channels, formats, windows and camera-like attributes."""
    path = str(path)
    check_input_file(path)
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise InputError(f"{shown(path)}: cannot open: {oiio_error() or 'unknown format or unreadable header'}")
    lines = [f"{shown(path)}: format {inp.format_name()}"]
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            s = inp.spec()
            name = s.getattribute("name") or "-"
            lines.append(f"  part {sub}: {name}{'  (deep)' if s.deep else ''}")
            fmts = [str(f) for f in s.channelformats] if s.channelformats else [str(s.format)] * s.nchannels
            lines.append("    channels: " + ", ".join(f"{n} ({t})" for n, t in zip(s.channelnames, fmts)))
            lines.append(f"    data window: {s.width}x{s.height} at ({s.x}, {s.y});  "
                         f"display window: {s.full_width}x{s.full_height} at ({s.full_x}, {s.full_y})")
            comp = s.getattribute("compression")
            if comp:
                lines.append(f"    compression: {comp}")
            for attr in s.extra_attribs:
                if attr.name.lower() in {a.lower() for a in _CAMERA_ATTRS} or attr.name.lower().startswith("camera"):
                    lines.append(f"    {attr.name}: {attr.value}")
            attrs = {a.name: a.value for a in s.extra_attribs}
            if any(k.lower().startswith(("worldtocamera", "cameratransform")) for k in attrs):
                from clfx.camera import header_writer

                w = header_writer({k.lower(): v for k, v in attrs.items()})
                lines.append(f"    header camera convention: {w.label} ({w.camera_space})")
            lines += _describe_cryptomatte(attrs, list(s.channelnames), path)
            sub += 1
    finally:
        inp.close()
    return "\n".join(lines)


def _describe_cryptomatte(attrs: dict, channels: list[str], path: str) -> list[str]:
    """``clfx info``'s lines of each Cryptomatte layer: ranks, manifest, every name with its id (or the problem)."""
    from clfx.cryptomatte import layers_from_header

    lines = []
    for layer in layers_from_header(attrs, channels, path):
        if layer.problem:
            lines.append(f"    cryptomatte layer {layer.name}: cannot be used: {layer.problem}")
            continue
        names = layer.manifest or {}
        where = "header" if layer.manifest_source == "header" else layer.manifest_source or "no manifest"
        lines.append(f"    cryptomatte layer {layer.name}: {len(layer.ranks)} ranks ({2 * len(layer.ranks)} ids a "
                     f"pixel), manifest ({where}): {len(names)} names (--matte NAME --matte-layer {layer.name})")
        lines += [f"      {printable(n)}  {bits:08x}" for n, bits in sorted(names.items())]
    return lines
