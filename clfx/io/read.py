"""Reading a frame's G-buffer from its files (:func:`read_frame`): channels found by name in every part, placed
into the display window, decoded by the policies clfx.io's docstring lists (sRGB, alpha, normals, non-finite
values); environment maps; Cryptomatte ranks and mattes."""
from __future__ import annotations

import dataclasses
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import clfx.cryptomatte as cm
from clfx.camera import CAMERA_WAYS, Camera, header_writer
from clfx.errors import InputError, UsageError, did_you_mean, shown
from clfx.gbuffer import BY_ROLE, MOTION_CONVENTIONS, NONFINITE_POLICIES, ROLE_ALIASES
from clfx.io.channels import CANDIDATES
from clfx.io.images import HALF_MAX, ROLES, SKY_DEPTH, ImageFile, Part, read_image_file
from clfx.limits import ReadLimits
from clfx.presets import convert_depth

log = logging.getLogger(__name__)


def display_window(a: np.ndarray, margins: tuple[int, int, int, int], display: tuple[int, int]) -> np.ndarray:
    """The ``display`` (width, height) window of an array that holds it and ``margins`` pixels more on each side
    (left, top, right, bottom: an overscan), or a fraction of such an array (a half-resolution buffer)."""
    left, top, right, bottom = margins
    w, h = display
    sy, sx = a.shape[0] / (h + top + bottom), a.shape[1] / (w + left + right)
    y0, x0 = round(top * sy), round(left * sx)
    return a[y0:y0 + round(h * sy), x0:x0 + round(w * sx)]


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
    #: pixels beyond the display window on each side (left, top, right, bottom) when an overscan was read whole
    #: (ReadRequest.overscan): the arrays and the camera are the data window's; :meth:`display` crops
    margins: tuple[int, int, int, int] = (0, 0, 0, 0)
    cryptomatte: np.ndarray | None = None  # (ranks, H, W, 4) float32 (id, coverage, id, coverage) of --matte
    matte: dict[str, int] = field(default_factory=dict)  # the selected names and their ids
    crypto_layer: Any = None  # the clfx.cryptomatte.CryptoLayer the ranks come from

    def display(self, a: np.ndarray) -> np.ndarray:
        """The display window of an array of this frame's size (or of a multiple of it: a half-resolution AOV)."""
        left, top, right, bottom = self.margins
        if not any(self.margins):
            return a
        return display_window(a, self.margins, (self.width - left - right, self.height - top - bottom))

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
    layer, ranks, f = read_cryptomatte(files, layer_name)
    frame.matte = cm.select(layer, matte)
    frame.cryptomatte, frame.crypto_layer = ranks, layer
    frame.sources["matte"] = (f"{f.path}: {layer.name} ({len(layer.ranks)} ranks), "
                              f"{len(frame.matte)} names: {', '.join(sorted(frame.matte))[:200]}")


def read_cryptomatte(files: list[ImageFile], layer_name: str | None = None, where: str = "--matte"):
    """(layer, ranks (n, H, W, 4) float32, the file) of the Cryptomatte layer ``layer_name`` (default: the first)
    of ``files``; a CryptomatteError naming the layer when it cannot be decoded."""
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


@dataclass(frozen=True)
class ReadRequest:
    """What :func:`read_frame` reads from a frame's files and how it decodes them: one per job (the channel names
    and conventions of its renderer preset and [io] options), the same for every frame.

    ``color`` ... ``motion`` name a role's channel or layer (None: found by the candidates of clfx.io.channels);
    ``require`` lists roles that must be found (a missing one is an :class:`InputError`, with ``require_why``'s
    reason for it); ``depth_meaning`` (axial, distance, inverse; :func:`clfx.presets.convert_depth`) says what the
    depth channel holds; ``normals_space`` auto, view or world; ``nonfinite`` error or repair; with
    ``camera_from_header`` and no camera, the camera comes from the first file whose header has one
    (:meth:`Camera.from_header`), and one that cannot be read is an error when ``camera_needed`` (a pass places
    pixels in view space), else one warning; ``matte`` names Cryptomatte objects (``matte_layer``: the layer,
    default the first) whose summed coverage becomes the selection mask (:mod:`clfx.cryptomatte`); ``limits``
    (:class:`~clfx.limits.ReadLimits`) is what each file's header may declare; ``overscan``: a data window that
    holds the display window and more is read whole (:attr:`Frame.margins`; the camera, given for the display
    window, is widened to it)."""

    color: str | None = None
    depth: str | None = None
    normals: str | None = None
    mask: str | None = None
    reflectivity: str | None = None
    albedo: str | None = None
    ids: str | None = None
    motion: str | None = None
    motion_convention: str | None = None
    normals_space: str = "auto"
    nonfinite: str = "error"
    require: tuple[str, ...] = ("color",)
    require_why: Any = None  # a mapping role -> why the chain needs it (looked up only when a role is missing)
    depth_meaning: str = "axial"
    camera_from_header: bool = False
    camera_needed: bool = True
    limits: ReadLimits | None = None
    matte: tuple[str, ...] = ()
    matte_layer: str | None = None
    overscan: bool = False  # read an overscan whole (Frame.margins), for the screen-space passes to see beyond

    def __post_init__(self) -> None:
        if self.nonfinite not in NONFINITE_POLICIES:
            raise InputError(f"nonfinite policy must be 'error' or 'repair', got {self.nonfinite!r}")
        if self.motion_convention not in (None, *MOTION_CONVENTIONS):
            raise InputError(f"motion convention must be one of {', '.join(MOTION_CONVENTIONS)}; "
                             f"got {self.motion_convention!r}")

    def channel(self, role: str) -> str | None:
        """The channel or layer name given for ``role`` (None: search the candidates)."""
        return getattr(self, role)


def read_frame(paths: list[str] | str, request: ReadRequest | None = None, *, camera: Camera | None = None,
               **options: Any) -> Frame:
    """Read a frame's G-buffer from one or several files (see the module docstring for the rules): what
    ``request`` asks for (:class:`ReadRequest`; its fields may also be given as keywords, over it), with the
    frame's ``camera`` (None: none, or the header's when the request says so)."""
    if options:
        request = dataclasses.replace(request, **options) if request else ReadRequest(**options)
    req = request or ReadRequest()
    if isinstance(paths, (str, Path)):
        paths = [str(paths)]
    if not paths:
        raise InputError("no input files given")
    check_roles(paths)
    files = []
    for spec in paths:
        role, p = parse_input_spec(str(spec))
        files.append(read_image_file(p, role, req.limits, overscan=req.overscan))
    w, h = files[0].width, files[0].height
    margins = files[0].margins
    for f in files[1:]:
        if f.margins != margins:
            raise InputError(f"input windows differ: {files[0].path} reaches {margins} px beyond its display window "
                             f"(left, top, right, bottom) but {f.path} {f.margins}; give every input the same "
                             f"overscan, or --no-overscan to use the display windows alone")
        if (f.width, f.height) != (w, h):
            raise InputError(
                f"input sizes differ: {files[0].path} is {w}x{h} but {f.path} is {f.width}x{f.height}"
            )
    dw, dh = w - margins[0] - margins[2], h - margins[1] - margins[3]
    if camera is None and req.camera_from_header:
        camera = _header_camera(files, dw, dh, req.camera_needed)
    if camera is not None and any(margins):
        camera = camera.overscanned(margins, (dw, dh))
    overrides = {r: req.channel(r) for r in ROLES}
    found: dict[str, tuple[ImageFile, Part, list[str], list[np.ndarray]]] = {}
    for r in ROLES:
        ordered = [f for f in files if f.role == r] + [f for f in files if f.role is None]
        for f in ordered:
            for names in CANDIDATES[r](f, overrides[r]):
                hit = f.find(names)
                if hit:
                    found[r] = (f, hit[0], names, hit[1])
                    break
            if r in found:
                break
        if r not in found and (r in req.require or overrides[r]):
            avail = "; ".join(f"{f.path}: {', '.join(f.channel_names())}" for f in files)
            what = f"channel {overrides[r]!r} found for {r}" if overrides[r] else f"{r} channel found"
            fix = f" ({BY_ROLE[r].give})" if r in BY_ROLE else ""  # the way out, e.g. --reconstruct-normals
            why = f"; the chain needs it for {req.require_why[r]}" if r in (req.require_why or {}) else ""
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
    rgba = _check_finite(rgba, f"{f.path} colour ({', '.join(names)})", req.nonfinite)
    frame = Frame(w, h, rgba, camera=camera, windows=f.windows, margins=margins)
    frame.sources["color"] = f"{f.path}: {', '.join(names)}"
    if req.color is None and names[0].split(".")[0] in _crypto_names(f) and len(names) == 3:
        log.warning("%s: no colour channel; the Cryptomatte preview %s is the colour", f.path,
                    ", ".join(names))
    if req.matte:
        if req.mask or any(f.role == "mask" for f in files):
            raise UsageError("give --matte or a mask (--mask, mask=FILE), not both: the matte is the selection mask")
        _read_matte(frame, files, req.matte, req.matte_layer)

    if "depth" in found:
        f, part, names, chans = found["depth"]
        if not part.is_float:
            raise InputError(f"{f.path}: depth channel {names[0]} is stored as integers; depth needs a float channel")

        d = convert_depth(chans[0].astype(np.float32, copy=True), req.depth_meaning, camera, f"{f.path} {names[0]}")
        d[~np.isfinite(d) | (d <= 0)] = SKY_DEPTH
        if part.covered is not None:
            d[~part.covered] = SKY_DEPTH
        frame.depth = d
        frame.sources["depth"] = f"{f.path}: {names[0]}" + ("" if req.depth_meaning == "axial" else f" ({req.depth_meaning})")

    if "normals" in found:
        f, part, names, chans = found["normals"]
        n = np.stack(chans[:3], axis=-1).astype(np.float32)
        if not part.is_float:
            n = 2.0 * n - 1.0
        n[~np.all(np.isfinite(n), axis=-1)] = 0.0
        if part.covered is not None:
            n[~part.covered] = 0.0
        space = req.normals_space
        if space == "auto":
            layer = names[0].rsplit(".", 1)[0]
            # Blender's view-layer Normal pass and Arnold's N are world space; V-Ray's normals element is in its
            # camera space (x right, y down, z forward: clfx.camera.HEADER_WRITERS); others are view space
            if header_writer(f.attrs).name == "vray" and layer.lower() == "normals":
                n = n * np.asarray(header_writer(f.attrs).view_flip, np.float32)
                space = "V-Ray camera"
            else:
                space = "world" if layer == "N" or layer.endswith(".Normal") else "view"
        if space == "world" and camera is None and "normals" not in req.require:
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
            raise InputError(f"normals space must be auto, view or world; got {req.normals_space!r}")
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
        conv = req.motion_convention or "y-up"  # Blender's Vector and Arnold's motionvector (docs/processing.md)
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
