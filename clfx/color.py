"""Colour management through OpenColorIO: configs, input-space matrices, display/view and LUT-file bakes.

OpenColorIO (the ``opencolorio`` package) is the colour engine; the kernels do the per-pixel work:

* **Input colour space -> working space** is a 3x3 matrix (``ColorSpacePass``, the first pass that reads colour).
  :func:`space_matrix` asks OCIO for the transform between the two spaces and refuses one that is not linear
  (a log or gamma encoding, a LUT) or not invertible.
* **Display/view (and look)**: OCIO builds the processor from the working space; :func:`bake_view` samples it on
  a lattice behind a log2 shaper and PostProcess applies the 3D LUT with tetrahedral interpolation instead of
  the analytic tonemap and encoding.
* **LUT files** (``.cube`` 1D and 3D, ``.spi1d``, ``.spi3d``, ``.csp``...) are read by OCIO. :func:`bake_file`
  keeps the file's own structure where it can: its domain (a scale and offset), its 1D table and its 3D grid
  (same nodes, so clfx interpolates the file's own values), and falls back to sampling OCIO's processor
  for anything else.

A :class:`LutBake` is what the kernel gets: ``out = lut3d(lut1d(shaper(M c + offset)))``, every stage optional.
"""
from __future__ import annotations

import dataclasses
import functools
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from clfx.errors import InputError, UsageError, did_you_mean, one_line, shown
from clfx.files import check_input_file

#: OCIO's built-in CG config: used when neither the setting nor $OCIO names a config
DEFAULT_CONFIG = "ocio://cg-config-latest"

#: short names of the working spaces, each with the colour-space names (or aliases) configs use for it
WORKING_SPACES: dict[str, tuple[str, ...]] = {
    "rec709": ("lin_rec709_scene", "lin_rec709", "Linear Rec.709 (sRGB)", "Utility - Linear - sRGB", "lin_srgb"),
    "acescg": ("lin_ap1_scene", "ACEScg", "lin_ap1", "ACES - ACEScg"),
}

#: Color Interop Forum ids / names a file may carry, mapped to WORKING_SPACES-style lookups
INTEROP_SPACES: dict[str, tuple[str, ...]] = {
    "lin_rec709_scene": WORKING_SPACES["rec709"],
    "lin_ap1_scene": WORKING_SPACES["acescg"],
    "lin_ap0_scene": ("lin_ap0_scene", "ACES2065-1", "lin_ap0", "ACES - ACES2065-1"),
    "lin_p3d65_scene": ("lin_p3d65_scene", "Linear P3-D65", "lin_p3d65"),
    "lin_rec2020_scene": ("lin_rec2020_scene", "Linear Rec.2020", "lin_rec2020"),
}

#: chromaticities (xy of R, G, B, white) of the linear spaces a file's EXR header may declare
CHROMATICITIES: dict[str, tuple[float, ...]] = {
    "lin_rec709_scene": (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290),
    "lin_ap1_scene": (0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767),
    "lin_ap0_scene": (0.7347, 0.2653, 0.0, 1.0, 0.0001, -0.077, 0.32168, 0.33767),
    "lin_p3d65_scene": (0.680, 0.320, 0.265, 0.690, 0.150, 0.060, 0.3127, 0.3290),
    "lin_rec2020_scene": (0.708, 0.292, 0.170, 0.797, 0.131, 0.046, 0.3127, 0.3290),
}

#: the log2 shaper of a baked view: s = (log2(x + 2^lo) - lo) / (hi - lo) on each working-space channel
VIEW_SHAPER = (-12.0, 10.0)

SHAPER_LINEAR, SHAPER_LOG2 = 0, 1


class ColorError(UsageError):
    """A colour-management request that cannot be met: an unknown space, display, view or look, a non-linear
    or non-invertible input transform (exit 2). An unreadable config or LUT file is a ColorFileError."""


class ColorFileError(InputError):
    """An OCIO config or LUT file that is missing or cannot be read (exit 1); the message names the file (and
    the line, for a malformed LUT)."""


def _ocio():
    try:
        import PyOpenColorIO
    except ImportError:  # pragma: no cover - opencolorio is a dependency
        raise UsageError("colour management needs OpenColorIO: pip install opencolorio") from None
    return PyOpenColorIO


def config_name(name: str | None) -> str:
    """The config to use: ``name``, else ``$OCIO``, else OCIO's built-in CG config."""
    return name or os.environ.get("OCIO") or DEFAULT_CONFIG


#: the largest OCIO config or LUT file handed to OpenColorIO (a 65^3 .cube is about 7 MB)
MAX_COLOR_FILE_BYTES = 256 << 20


def check_color_file(path: str, what: str) -> None:
    """ColorFileError unless ``path`` is a regular file of at most :data:`MAX_COLOR_FILE_BYTES` (OpenColorIO
    opens it by name: a FIFO would block it, /dev/zero fill the memory)."""
    try:
        check_input_file(path, what)
    except InputError as exc:
        hint = " (give a config.ocio path or ocio://cg-config-latest)" if what == "OCIO config" else ""
        raise ColorFileError(f"{what} {exc}{hint}") from None
    size = Path(path).stat().st_size
    if size > MAX_COLOR_FILE_BYTES:
        raise ColorFileError(f"{what} {shown(path)}: {size / 2**20:.0f} MiB; at most "
                             f"{MAX_COLOR_FILE_BYTES >> 20} MiB is read")


@functools.lru_cache(maxsize=8)
def _load(name: str, mtime: float):
    ocio = _ocio()
    if not name.startswith("ocio://"):
        check_color_file(name, "OCIO config")
    try:
        return ocio.Config.CreateFromFile(name)
    except Exception as exc:
        raise ColorFileError(f"OCIO config {name}: {one_line(exc)}") from None


def load_config(name: str | None = None):
    """The OCIO config ``name`` (see :func:`config_name`), cached per path and modification time."""
    name = config_name(name)
    mtime = 0.0 if name.startswith("ocio://") else (Path(name).stat().st_mtime if Path(name).is_file() else -1.0)
    return _load(name, mtime)


def resolve_space(config, name: str, what: str = "colour space") -> str:
    """The config's colour-space name for ``name``: a name, an alias, or a short working-space name
    (``rec709``, ``acescg``) or interop id. Unknown names are a ColorError with a did-you-mean."""
    for cand in (name,) + WORKING_SPACES.get(name.lower(), ()) + INTEROP_SPACES.get(name, ()):
        cs = config.getColorSpace(cand)
        if cs is not None:
            return cs.getName()
    names = list(config.getColorSpaceNames()) + list(WORKING_SPACES)
    raise ColorError(f"{what} {name!r} is not in OCIO config {config.getName() or '(unnamed)'}"
                     f"{did_you_mean(name, names)}; `clfx ocio --list` shows its spaces")


def _apply(processor, rgb: np.ndarray) -> np.ndarray:
    """OCIO's CPU processor on an (N, 3) array (float32, a copy)."""
    a = np.ascontiguousarray(rgb, np.float32).copy()
    processor.getDefaultCPUProcessor().applyRGB(a)
    return a


@functools.lru_cache(maxsize=32)
def _space_matrix(config_key: str, src: str, dst: str) -> tuple[float, ...]:
    config = load_config(config_key)
    s, d = resolve_space(config, src, "input colour space"), resolve_space(config, dst, "working space")
    proc = config.getProcessor(s, d)
    m = _apply(proc, np.eye(3)).T.astype(np.float64)  # column j = image of e_j
    off = _apply(proc, np.zeros((1, 3)))[0].astype(np.float64)
    # linear means M x for every x: probe bright, dark, negative and mixed colours
    rng = np.random.default_rng(1)
    probe = np.concatenate([rng.uniform(-1, 1, (64, 3)), rng.uniform(0, 100, (64, 3)),
                            rng.uniform(0, 1e-3, (64, 3)), np.eye(3) * 50.0])
    got = _apply(proc, probe).astype(np.float64)
    want = probe @ m.T
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    if not np.all(np.isfinite(got)) or np.abs(off).max() > 1e-7 or err.max() > 1e-5:
        err = np.where(np.isfinite(err), err, np.inf)
        raise ColorError(f"the OCIO transform from {s!r} to {d!r} is not a 3x3 matrix (a log or gamma encoding, "
                         f"a curve or a LUT: off a matrix by {err.max():.3g}); clfx converts only linear input spaces: give "
                         f"the file's linear colour space, or convert it first")
    if abs(np.linalg.det(m)) < 1e-6:
        raise ColorError(f"the transform from {s!r} to {d!r} is not invertible (determinant {np.linalg.det(m):.3g})")
    return tuple(float(v) for v in m.ravel())


def space_matrix(src: str, dst: str, config: str | None = None) -> np.ndarray:
    """The 3x3 matrix (float64, row-major: ``dst = M @ src``) of OCIO's transform between two colour spaces
    of ``config``; a ColorError when they are unknown or the transform is not linear and invertible."""
    return np.array(_space_matrix(config_name(config), src, dst)).reshape(3, 3)


def space_from_metadata(attrs: dict) -> str | None:
    """The linear colour space an image file declares: an OCIO ``colorspace`` attribute, an interop id
    (``colorInteropID``), or EXR ``chromaticities`` of a known space; None when it declares none.

    OpenImageIO's own ``oiio:ColorSpace`` guess is not a declaration and is not read.
    """
    for key in ("colorspace", "ocio:colorspace", "clfx:colorspace", "colorInteropID"):
        v = attrs.get(key)
        if isinstance(v, str) and v.strip():
            return v.strip()
    chrom = attrs.get("chromaticities")
    if chrom is not None:
        try:
            c = np.asarray(chrom, np.float64).ravel()
        except (TypeError, ValueError):
            c = np.zeros(0)
        if c.size == 8:
            for name, ref in CHROMATICITIES.items():
                if np.abs(c - np.asarray(ref)).max() < 2e-3:
                    return name
            raise ColorError(f"the file's chromaticities {tuple(round(float(v), 4) for v in c)} are not a space "
                             f"clfx knows (Rec.709, AP1, AP0, P3-D65, Rec.2020): give --input-colorspace")
    return None


def chromaticities_of(space: str) -> tuple[float, ...] | None:
    """The EXR chromaticities of a short working-space name or interop id, when clfx knows them."""
    key = {"rec709": "lin_rec709_scene", "acescg": "lin_ap1_scene"}.get(space.lower(), space)
    for interop, names in INTEROP_SPACES.items():
        if key == interop or key in names:
            return CHROMATICITIES[interop]
    return None


# ---------------------------------------------------------------------------------------------------
# display / view / look
# ---------------------------------------------------------------------------------------------------
def resolve_view(config, display: str | None, view: str | None, look: str | None) -> tuple[str, str, str | None]:
    """(display, view, look) of ``config``: the defaults where None, each checked with a did-you-mean."""
    displays = list(config.getDisplays())
    d = display or config.getDefaultDisplay()
    if d not in displays:
        raise ColorError(f"display {d!r} is not in the OCIO config{did_you_mean(d, displays)}; "
                         f"displays: {', '.join(displays)}")
    views = list(config.getViews(d))
    v = view or config.getDefaultView(d)
    if v not in views:
        raise ColorError(f"view {v!r} is not a view of display {d!r}{did_you_mean(v, views)}; "
                         f"views: {', '.join(views)}")
    if look:
        looks = [lk.getName() for lk in config.getLooks()]
        for one in [x.strip() for x in look.replace("+", ",").split(",") if x.strip()]:
            if one.lstrip("+-") not in looks:
                raise ColorError(f"look {one!r} is not in the OCIO config{did_you_mean(one, looks)}; "
                                 f"looks: {', '.join(looks) or 'none'}")
    return d, v, look or None


def view_space(config, display: str, view: str) -> str | None:
    """The colour space a display/view's values are in (OCIO's "<USE_DISPLAY_NAME>": the display's name)."""
    space = config.getDisplayViewColorSpaceName(display, view)
    return display if space == "<USE_DISPLAY_NAME>" else (space or None)


def view_processor(config, working: str, display: str, view: str, look: str | None):
    """OCIO's processor from the working space through the display/view (and the look, when given)."""
    ocio = _ocio()
    if look:
        pipe = ocio.LegacyViewingPipeline()
        pipe.setDisplayViewTransform(ocio.DisplayViewTransform(src=working, display=display, view=view))
        pipe.setLooksOverride(look)
        pipe.setLooksOverrideEnabled(True)
        return pipe.getProcessor(config)
    return config.getProcessor(ocio.DisplayViewTransform(src=working, display=display, view=view))


@dataclass(frozen=True, eq=False)
class LutBake:
    """A colour transform in the form the kernel applies: ``lut3d(lut1d(shaper(matrix @ c + offset)))``.

    ``shaper`` is SHAPER_LINEAR (clamp to [0, 1]) or SHAPER_LOG2 (``(log2(max(x, 0) + 2^lo) - lo) / (hi - lo)``,
    clamped); ``lut1d`` is (n, 3), one table per channel over [0, 1], linearly interpolated; ``lut3d`` is
    (n, n, n, 3) indexed [b, g, r] (red fastest, like .cube), tetrahedrally interpolated. ``display`` is True
    when the result is display code values (a view, or a LUT file) rather than scene-linear colour.
    """

    matrix: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    shaper: int = SHAPER_LINEAR
    lo: float = 0.0
    hi: float = 1.0
    lut1d: np.ndarray | None = None
    lut3d: np.ndarray | None = None
    description: str = ""

    def params(self) -> np.ndarray:
        """The 16 floats the kernel reads: matrix (row-major 9), offset (3), lo, hi, 2^lo, 1 / (hi - lo)."""
        return np.concatenate([np.asarray(self.matrix, np.float64).ravel(), np.asarray(self.offset).ravel(),
                               [self.lo, self.hi, 2.0 ** self.lo, 1.0 / (self.hi - self.lo)]]).astype(np.float32)

    def shape(self, rgb: np.ndarray) -> np.ndarray:
        """The lattice coordinate in [0, 1] of colours (N, 3): matrix, offset and shaper."""
        x = np.asarray(rgb, np.float64) @ np.asarray(self.matrix).T + self.offset
        if self.shaper == SHAPER_LOG2:
            x = (np.log2(np.maximum(x, 0.0) + 2.0 ** self.lo) - self.lo) / (self.hi - self.lo)
        return np.clip(x, 0.0, 1.0)

    def unshape(self, s: np.ndarray) -> np.ndarray:
        """Colours whose lattice coordinate is ``s`` (the inverse of :meth:`shape` inside the domain)."""
        s = np.asarray(s, np.float64)
        if self.shaper == SHAPER_LOG2:
            s = 2.0 ** (self.lo + s * (self.hi - self.lo)) - 2.0 ** self.lo
        return (s - self.offset) @ np.linalg.inv(np.asarray(self.matrix)).T


def lattice(n: int) -> np.ndarray:
    """The (n^3, 3) nodes of an n-point lattice over [0, 1]^3 in LutBake order (index [b, g, r])."""
    s = np.linspace(0.0, 1.0, n)
    b, g, r = np.meshgrid(s, s, s, indexing="ij")
    return np.stack([r, g, b], -1).reshape(-1, 3)


@functools.lru_cache(maxsize=8)
def bake_view(config: str | None, working: str, display: str | None, view: str | None, look: str | None,
              size: int) -> LutBake:
    """The display/view (and look) of ``config`` from ``working`` as a log2-shaped ``size``^3 LUT."""
    cfg = load_config(config)
    work = resolve_space(cfg, working, "working space")
    d, v, lk = resolve_view(cfg, display, view, look)
    proc = view_processor(cfg, work, d, v, lk)
    lo, hi = VIEW_SHAPER
    b = LutBake(shaper=SHAPER_LOG2, lo=lo, hi=hi, description=f"{d} / {v}" + (f" / {lk}" if lk else ""))
    return dataclasses.replace(b, lut3d=_apply(proc, b.unshape(lattice(size))).reshape(size, size, size, 3))


_LINE = re.compile(r"[Aa]t line \(?(\d+)\)?:?\s*(.*?)(?:\s{2,}|$)")


def _lut_file_error(path: str, exc: Exception) -> ColorFileError:
    """OCIO's several-format, several-line message as 'FILE line N: what'."""
    text = str(exc)
    m = _LINE.search(text)
    if m:
        return ColorFileError(f"{shown(path)} line {m.group(1)}: {m.group(2).strip().rstrip('.')} (not a LUT OCIO can read)")
    return ColorFileError(f"{shown(path)}: {one_line(text)}")


def bake_file(path: str | Path, size: int = 65) -> LutBake:
    """A LUT file read through OCIO, kept in its own structure where it can be (see the module docstring)."""
    path = str(path)
    check_color_file(path, "LUT file")
    st = Path(path).stat()
    return _bake_file(path, st.st_mtime_ns, st.st_size, size)


@functools.lru_cache(maxsize=8)
def _bake_file(path: str, _mtime: int, _size: int, size: int) -> LutBake:
    ocio = _ocio()
    cfg = ocio.Config.CreateRaw()
    try:
        proc = cfg.getProcessor(ocio.FileTransform(path))
        if any(isinstance(op, ocio.Lut3DTransform) for op in proc.createGroupTransform()):
            proc = cfg.getProcessor(ocio.FileTransform(path, interpolation=ocio.INTERP_TETRAHEDRAL))  # as clfx
    except Exception as exc:
        raise _lut_file_error(path, exc) from None
    ops = list(proc.createGroupTransform())
    m, off = np.eye(3), np.zeros(3)
    lut1d = lut3d = None
    structured = True
    for op in ops:
        if isinstance(op, ocio.MatrixTransform) and lut1d is None and lut3d is None:
            mm = np.asarray(op.getMatrix(), np.float64).reshape(4, 4)
            o = np.asarray(op.getOffset(), np.float64)
            m, off = mm[:3, :3] @ m, mm[:3, :3] @ off + o[:3]
        elif isinstance(op, ocio.Lut1DTransform) and lut1d is None and lut3d is None and not op.getInputHalfDomain():
            n = op.getLength()
            lut1d = np.array([op.getValue(i) for i in range(n)], np.float64)
        elif isinstance(op, ocio.Lut3DTransform) and lut3d is None:
            n = op.getGridSize()
            g = np.empty((n, n, n, 3))
            for bi in range(n):
                for gi in range(n):
                    for ri in range(n):
                        g[bi, gi, ri] = op.getValue(ri, gi, bi)
            lut3d = g
        else:
            structured = False
    name = Path(path).name
    if structured and (lut1d is not None or lut3d is not None):
        return LutBake(matrix=m, offset=off, lut1d=lut1d, lut3d=lut3d, description=name)
    # anything else (a .csp prelut, a 1D shaper before the cube, a log step, a range): keep the file's domain
    # (its leading scale and offset) and sample OCIO's processor on a size^3 lattice over it
    if abs(np.linalg.det(m)) < 1e-12:
        m, off = np.eye(3), np.zeros(3)
    domain = LutBake(matrix=m, offset=off, description=f"{name} (sampled {size}^3)")
    return dataclasses.replace(domain, lut3d=_apply(proc, domain.unshape(lattice(size))).reshape(size, size, size, 3))


def apply_bake(b: LutBake, rgb: np.ndarray) -> np.ndarray:
    """The bake on the host (float64), for tests and the accuracy table: tetrahedral like the kernel."""
    s = b.shape(np.asarray(rgb, np.float64).reshape(-1, 3))
    if b.lut1d is not None:
        n = b.lut1d.shape[0]
        p = s * (n - 1)
        i0 = np.clip(np.floor(p).astype(int), 0, n - 2)
        f = p - i0
        s = np.stack([b.lut1d[i0[:, c], c] * (1 - f[:, c]) + b.lut1d[i0[:, c] + 1, c] * f[:, c] for c in range(3)], -1)
    if b.lut3d is not None:
        s = tetrahedral(b.lut3d, s)
    return s.reshape(np.shape(rgb))


def tetrahedral(lut: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Tetrahedral interpolation of an (n, n, n, 3) [b, g, r] lattice at (N, 3) coordinates in [0, 1]."""
    n = lut.shape[0]
    p = np.clip(s, 0.0, 1.0) * (n - 1)
    i = np.clip(np.floor(p).astype(int), 0, n - 2)
    f = p - i
    r0, g0, b0 = i[:, 0], i[:, 1], i[:, 2]

    def c(dr, dg, db):
        return lut[b0 + db, g0 + dg, r0 + dr]

    x, y, z = f[:, 0:1], f[:, 1:2], f[:, 2:3]
    c000, c111 = c(0, 0, 0), c(1, 1, 1)
    xy, yz, xz = x > y, y > z, x > z
    out = np.where(xy & yz, (1 - x) * c000 + (x - y) * c(1, 0, 0) + (y - z) * c(1, 1, 0) + z * c111,
          np.where(xy & xz, (1 - x) * c000 + (x - z) * c(1, 0, 0) + (z - y) * c(1, 0, 1) + y * c111,
          np.where(xy, (1 - z) * c000 + (z - x) * c(0, 0, 1) + (x - y) * c(1, 0, 1) + y * c111,
          np.where(~yz, (1 - z) * c000 + (z - y) * c(0, 0, 1) + (y - x) * c(0, 1, 1) + x * c111,
          np.where(xz, (1 - y) * c000 + (y - x) * c(0, 1, 0) + (x - z) * c(1, 1, 0) + z * c111,
                   (1 - y) * c000 + (y - z) * c(0, 1, 0) + (z - x) * c(0, 1, 1) + x * c111)))))
    return out


def describe_config(name: str | None = None) -> str:
    """What `clfx ocio --list` prints: the config, its displays with their views, looks and colour spaces."""
    cfg = load_config(name)
    lines = [f"config: {config_name(name)} ({cfg.getName() or 'unnamed'})",
             f"default display: {cfg.getDefaultDisplay()}, view: {cfg.getDefaultView(cfg.getDefaultDisplay())}",
             "displays and views:"]
    for d in cfg.getDisplays():
        lines.append(f"  {d}")
        lines += [f"    {v}" for v in cfg.getViews(d)]
    looks = [lk.getName() for lk in cfg.getLooks()]
    lines.append("looks: " + (", ".join(looks) if looks else "none"))
    lines.append("colour spaces:")
    lines += [f"  {n}" for n in cfg.getColorSpaceNames()]
    return "\n".join(lines)
