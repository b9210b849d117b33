"""Pinhole camera: intrinsics in pixels, an optional world-to-view matrix, clip range and thin-lens values.

Conventions (docs/conventions.md, section 1): view space is right-handed, the camera looks down -Z, +X right,
+Y up. A view point (x, y, z), z < 0, projects to pixel ``u = cx + fx * x / -z``, ``v = cy - fy * y / -z``
(pixel centres at +0.5, row 0 at the top). Matrices are 4x4 for column vectors (``p_view = M @ p_world``).
"""
from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from clfx.errors import ClfxError, InputError, shown
from clfx.files import read_input_text

#: which image side a sensor size spans (Blender's sensor fit): auto the larger, or horizontal, vertical
SENSOR_FITS = ("auto", "horizontal", "vertical")

#: the largest camera file read (one camera is a few hundred bytes)
MAX_CAMERA_BYTES = 4 << 20

log = logging.getLogger(__name__)

#: how a user gives clfx a camera (one wording for every "needs the camera" error)
CAMERA_WAYS = "give --camera cam.json, --fov DEGREES, or --focal-length MM with --sensor MM"


def _wrong_shape_is_input_error(what: str, fn, *args):
    """``fn(*args)``, with a value of the wrong type or shape ("fov_y": "abc", a 3x3 matrix, a null where a
    number belongs) turned into one InputError line that starts with ``what``; clfx's own errors pass."""
    try:
        return fn(*args)
    except ClfxError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, ArithmeticError, AttributeError) as exc:
        raise InputError(f"{what} has the wrong type or shape ({type(exc).__name__}: {exc})") from exc


@dataclass(frozen=True)
class HeaderWriter:
    """How one renderer writes its camera into an image header (docs/processing.md, "Header cameras")."""

    name: str  # vray, arnold, nuke, openexr
    label: str
    prefix: str | None  # a header attribute prefix that names the writer (lower case)
    view_flip: tuple[float, float, float]  # camera space -> clfx view space (x right, y up, looking down -z)
    camera_space: str
    intrinsics: str  # "ndc": worldToNDC ((0, 0) top-left, (1, 1) bottom-right) else CameraFov; "fov": CameraFov


#: the writers clfx tells apart, first match wins (a file that Nuke re-saved keeps Arnold's camera attributes)
HEADER_WRITERS: tuple[HeaderWriter, ...] = (
    HeaderWriter("vray", "V-Ray", "vrayinfo/", (1.0, -1.0, -1.0), "right-handed, x right, y down, z forward",
                 "fov"),
    HeaderWriter("arnold", "Arnold", "arnold/", (1.0, 1.0, -1.0), "left-handed, x right, y up, z forward", "fov"),
    HeaderWriter("nuke", "Nuke", "nuke/", (1.0, 1.0, -1.0), "left-handed, x right, y up, z forward (OpenEXR)",
                 "ndc"),
    HeaderWriter("openexr", "OpenEXR standard (RenderMan)", None, (1.0, 1.0, -1.0),
                 "left-handed, x right, y up, z forward", "ndc"),
)


def header_writer(attrs: dict[str, Any]) -> HeaderWriter:
    """The writer of a header (its attribute names compared without case)."""
    keys = [str(k).lower() for k in attrs]
    for w in HEADER_WRITERS:
        if w.prefix is None or any(k.startswith(w.prefix) for k in keys):
            return w
    return HEADER_WRITERS[-1]


def _world_to_view(w2c: np.ndarray, writer: HeaderWriter, source: str) -> tuple[np.ndarray, str]:
    """A header's worldToCamera in clfx's view space, by the writer's convention; a matrix that is a proper
    rotation only without that flip is a right-handed writer's (read with OpenGL axes)."""
    flipped = np.diag([*writer.view_flip, 1.0]) @ w2c
    if np.linalg.det(flipped[:3, :3]) < 0 < np.linalg.det(w2c[:3, :3]) and writer.name != "vray":
        return w2c, "worldToCamera, right-handed (x right, y up, looking down -z: a proper rotation only so)"
    return flipped, f"worldToCamera, {writer.camera_space}"


@dataclass(frozen=True)
class Camera:
    """A pinhole camera for a ``width`` x ``height`` frame."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    world_to_view: np.ndarray | None = None
    near: float | None = None
    far: float | None = None
    focal_length_mm: float | None = None
    sensor_height_mm: float | None = None
    f_stop: float | None = None
    focus_distance: float | None = None
    #: where a header camera came from ("V-Ray: worldToCamera, right-handed, ..."); None for other cameras
    header_convention: str | None = field(default=None, compare=False)

    # -- constructors -----------------------------------------------------------------------------------
    @classmethod
    def from_fov(cls, width: int, height: int, fov_y_deg: float, **kw: Any) -> "Camera":
        """Vertical field of view in degrees, square pixels, centred principal point."""
        if not 0.0 < fov_y_deg < 180.0:
            raise InputError(f"vertical field of view must be in (0, 180) degrees; got {fov_y_deg}")
        f = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2.0)
        return cls(width, height, f, f, width / 2.0, height / 2.0, **kw)

    @classmethod
    def from_focal_length(cls, width: int, height: int, focal_mm: float, sensor_mm: float | tuple[float, float],
                          fit: str = "auto", **kw: Any) -> "Camera":
        """Focal length and sensor size in mm. ``sensor_mm`` is one size along ``fit`` or (width, height).

        ``fit`` is Blender's sensor fit: ``auto`` fits the larger image side, ``horizontal`` the width,
        ``vertical`` the height. With (width, height) and ``auto``, the side that matches the fit is used.
        """
        if focal_mm <= 0:
            raise InputError(f"focal length must be positive; got {focal_mm}")
        if isinstance(sensor_mm, (tuple, list)):
            sw, sh = (float(v) for v in sensor_mm)
        else:
            sw = sh = float(sensor_mm)
        if sw <= 0 or sh <= 0:
            raise InputError(f"sensor size must be positive; got {sensor_mm}")
        fit = fit.lower()
        if fit == "auto":
            fit = "horizontal" if width >= height else "vertical"
        if fit == "horizontal":
            f = focal_mm / sw * width
            sensor_h = sw * height / width
        elif fit == "vertical":
            f = focal_mm / sh * height
            sensor_h = sh
        else:
            raise InputError(f"sensor fit must be auto, horizontal or vertical; got {fit!r}")
        kw.setdefault("focal_length_mm", focal_mm)
        kw.setdefault("sensor_height_mm", sensor_h)
        return cls(width, height, f, f, width / 2.0, height / 2.0, **kw)

    @classmethod
    def look_at(cls, width: int, height: int, fov_y_deg: float, eye, target, up=(0.0, 1.0, 0.0)) -> "Camera":
        eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
        back = eye - target
        back /= np.linalg.norm(back)
        right = np.cross(up, back)
        right /= np.linalg.norm(right)
        true_up = np.cross(back, right)
        c2w = np.eye(4)
        c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, true_up, back, eye
        return cls.from_fov(width, height, fov_y_deg, world_to_view=np.linalg.inv(c2w))

    @classmethod
    def from_projection(cls, width: int, height: int, projection, **kw: Any) -> "Camera":
        """From an OpenGL-style 4x4 perspective clip matrix (column vectors, view space looking down -Z).

        ``x_ndc = (P00 x + P02 z) / -z`` maps to pixels with ``u = (x_ndc + 1) W / 2`` and ``v = (1 - y_ndc) H / 2``,
        so ``fx = P00 W / 2``, ``cx = (1 - P02) W / 2``, ``fy = P11 H / 2``, ``cy = (1 + P12) H / 2``; near and far come
        from P22 and P23. Skewed, orthographic or otherwise non-pinhole matrices are refused.
        """
        P = _matrix(projection, "projection", "projection")
        if not (abs(P[0, 1]) < 1e-9 and abs(P[1, 0]) < 1e-9 and np.allclose(P[3], (0, 0, -1, 0), atol=1e-9)
                and P[0, 0] > 0 and P[1, 1] > 0 and abs(P[0, 3]) < 1e-9 and abs(P[1, 3]) < 1e-9):
            raise InputError("projection matrix is not a pinhole perspective (expected OpenGL layout, no skew, "
                             f"last row (0, 0, -1, 0)); got {P.tolist()}")
        if abs(P[2, 2] - 1) > 1e-12 and abs(P[2, 2] + 1) > 1e-12 and P[2, 3] != 0:
            kw.setdefault("near", float(P[2, 3] / (P[2, 2] - 1)))
            kw.setdefault("far", float(P[2, 3] / (P[2, 2] + 1)))
        return cls(width, height, P[0, 0] * width / 2, P[1, 1] * height / 2, (1 - P[0, 2]) * width / 2,
                   (1 + P[1, 2]) * height / 2, **kw)

    @classmethod
    def from_header(cls, attrs: dict[str, Any], width: int, height: int, source: str = "header") -> "Camera | None":
        """A camera from image header attributes (keys compared without case), or None when there is none.

        The writer is told from the header (:func:`header_writer`: ``vrayInfo/*``, ``arnold/*``, ``nuke/*``,
        else the OpenEXR standard attributes as RenderMan writes them) and its convention applied
        (:data:`HEADER_WRITERS`; docs/processing.md, "Header cameras"): the camera space of its
        ``worldToCamera`` (turned into clfx's right-handed -z view space) and where its intrinsics are
        (``worldToNDC``, or the horizontal ``CameraFov``). A matrix that is a proper rotation only without the
        writer's flip comes from a right-handed writer and is read as one (OpenGL axes). V-Ray's older
        ``cameraTransform`` (camera-to-world) is inverted. Clip range from ``cameraNearClip``/``cameraFarClip`` or
        ``clipNear``/``clipFar``. Matrices are validated (finite, proper rotation; worldToNDC must not equal
        worldToCamera, which some writers emit by mistake); a bad one is an InputError naming the attribute.
        ``Camera.header_convention`` says afterwards which convention was used.
        """
        return _wrong_shape_is_input_error(f"{source}: a camera attribute", cls._from_header, attrs, width, height,
                                           source)

    @classmethod
    def _from_header(cls, attrs: dict[str, Any], width: int, height: int, source: str) -> "Camera | None":
        a = {str(k).lower(): v for k, v in attrs.items()}
        writer = header_writer(a)

        def mat(key: str) -> np.ndarray | None:
            v = a.get(key.lower())
            if v is None:
                return None
            m = _matrix(np.asarray(v, dtype=np.float64).reshape(-1), source, key)
            if not np.all(np.isfinite(m)):
                raise InputError(f"{source}: {key} is not finite")
            return m.T  # row-vector storage -> column-vector matrix

        w2c, attr = mat("worldToCamera"), "worldToCamera"
        if w2c is not None:
            w2v, how = _world_to_view(w2c, writer, source)
        elif (c2w := mat("cameraTransform")) is not None:
            attr, how = "cameraTransform", "cameraTransform, camera-to-world looking down -z"
            try:
                w2v = np.linalg.inv(c2w)
            except np.linalg.LinAlgError:
                raise InputError(f"{source}: cameraTransform is singular") from None
        else:
            return None
        if abs(w2v[3, 3]) > 1e-12:
            w2v = w2v / w2v[3, 3]
        check_world_to_view(w2v, f"{source}: {attr}")
        kw: dict[str, Any] = {"world_to_view": w2v}
        near = a.get("cameranearclip", a.get("clipnear"))
        far = a.get("camerafarclip", a.get("clipfar"))
        if near is not None and float(near) > 0.0:  # V-Ray writes 0: no near clip
            kw["near"] = float(near)
        if far is not None and kw.get("near", 0.0) < float(far) < 1e30:  # and 1e30: no far clip
            kw["far"] = float(far)
        ndc = mat("worldToNDC")
        fov = a.get("camerafov")
        if ndc is not None and w2c is not None and writer.intrinsics == "ndc":
            if np.allclose(ndc, w2c, atol=1e-9):
                raise InputError(f"{source}: worldToNDC equals worldToCamera (a writer bug); give the camera with "
                                 f"--camera or --fov")
            cam = cls._from_ndc(ndc @ np.linalg.inv(w2c), width, height, source, kw)
            how += "; intrinsics from worldToNDC"
        else:
            if fov is None:
                raise InputError(f"{source}: the header has a camera matrix but no worldToNDC or CameraFov; give "
                                 f"the field of view with --fov or --camera")
            f = 0.5 * width / math.tan(math.radians(float(fov)) / 2.0)
            cam = cls(width, height, f, f, width / 2.0, height / 2.0, **kw)
            how += f"; CameraFov {float(fov):g} deg, horizontal"
        cam.validate()
        return replace(cam, header_convention=f"{writer.label}: {how}")

    @classmethod
    def _from_ndc(cls, c: np.ndarray, width: int, height: int, source: str, kw: dict) -> "Camera":
        """Intrinsics from a left-handed camera-space -> NDC matrix (column vectors)."""
        if abs(c[3, 2]) < 1e-12:
            raise InputError(f"{source}: worldToNDC is not a perspective projection")
        c = c / c[3, 2]
        if not (abs(c[3, 0]) < 1e-6 and abs(c[3, 1]) < 1e-6 and abs(c[0, 1]) < 1e-6 and abs(c[1, 0]) < 1e-6):
            raise InputError(f"{source}: worldToNDC is skewed or not a pinhole projection")
        fx, cx = c[0, 0] * width, c[0, 2] * width
        fy, cy = -c[1, 1] * height, c[1, 2] * height
        if fx < 0 and fy < 0:
            raise InputError(f"{source}: worldToNDC maps the view upside down")
        return cls(width, height, float(fx), float(fy), float(cx), float(cy), **kw)

    @classmethod
    def from_json(cls, path: str | Path, width: int | None = None, height: int | None = None) -> "Camera":
        """Read a camera sidecar: the schema in docs/processing.md ("Camera sidecar"), which is what
        tools/export_camera_blender.py writes (Blender's camera), plus the spellings other tools write (keys
        compare without case and underscores: ``worldToCamera``, ``w2c``, ``transform_matrix``, ``fl_x``,
        ``camera_angle_x``, ``lens``...).

        Intrinsics, first found: ``intrinsics_px`` {fx, fy, cx, cy} (or top-level fx/fl_x...); vertical FOV
        (``fov_vertical_deg``, ``fovy``; ``_rad``/``yfov`` in radians); horizontal FOV (``fov_horizontal_deg``,
        ``camera_angle_x`` in radians); ``focal_length_mm`` + ``sensor_width_mm``/``sensor_height_mm`` +
        ``sensor_fit``; ``projection_opengl``. ``shift_x``/``shift_y`` (Blender, in units of the larger image
        side) or ``principal_point`` [cx, cy] px move the principal point. Extrinsics: ``world_to_camera`` or
        ``camera_to_world`` (4x4, row by row, column vectors), in the ``convention`` given: ``opengl``/``blender``
        (camera looks down -Z, +Y up; the default) or ``opencv`` (+Z forward, +Y down). Optional: clip range,
        ``f_stop`` and ``focus_distance`` (also inside a ``dof`` table) for physical depth of field.
        """
        try:
            data = json.loads(read_input_text(path, "camera file", MAX_CAMERA_BYTES))
        except json.JSONDecodeError as exc:
            raise InputError(f"camera file {path} is not valid JSON: {exc}") from exc
        except RecursionError:
            raise InputError(f"camera file {path} is nested too deeply to be a camera") from None
        if not isinstance(data, dict):
            raise InputError(f"camera file {path} must hold a JSON object")
        return _wrong_shape_is_input_error(f"camera file {path}: a value", cls._from_json_data, path, data, width,
                                           height)

    @classmethod
    def _from_json_data(cls, path, data: dict, width: int | None, height: int | None) -> "Camera":
        flat = {_key(k): v for k, v in data.items()}
        for sub in ("dof", "intrinsics_px", "intrinsics"):
            if isinstance(flat.get(_key(sub)), dict):
                flat.update({_key(k): v for k, v in flat[_key(sub)].items() if _key(k) not in flat or sub != "dof"})

        def get(*names, default=None):
            for n in names:
                if _key(n) in flat and flat[_key(n)] is not None:
                    return flat[_key(n)]
            return default

        res = get("resolution", "image_size")
        if res is None and get("width", "w") is not None:
            res = (get("width", "w"), get("height", "h"))
        rw, rh = (int(res[0]), int(res[1])) if res else (width, height)
        if rw is None or rh is None:
            raise InputError(f"camera file {path} has no resolution and no frame size was given")
        convention = str(get("convention", "camera_convention", default="opengl")).lower()
        if convention not in ("opengl", "blender", "opencv"):
            raise InputError(f"camera file {path}: convention must be opengl, blender or opencv; got {convention!r}")
        kw: dict[str, Any] = {}
        m = get("world_to_camera", "world_to_view", "w2c", "view_matrix")
        if m is not None:
            m = _matrix(m, path, "world_to_camera")
        elif (c2w := get("camera_to_world", "c2w", "transform_matrix", "matrix_world")) is not None:
            try:
                m = np.linalg.inv(_matrix(c2w, path, "camera_to_world"))
            except np.linalg.LinAlgError:
                raise InputError(f"camera file {path}: camera_to_world is singular") from None
        if m is not None:
            if convention == "opencv":
                m = np.diag([1.0, -1.0, -1.0, 1.0]) @ m
            check_world_to_view(m, f"camera file {path}: world_to_camera")
            kw["world_to_view"] = m
        kw["near"] = get("clip_start", "near", "znear", "clip_near")
        kw["far"] = get("clip_end", "far", "zfar", "clip_far")
        kw["f_stop"] = get("f_stop", "fstop", "aperture_fstop")
        kw["focus_distance"] = get("focus_distance", "focusdistance")
        focal = get("focal_length_mm", "focal_length", "lens")
        sensor_w = get("sensor_width_mm", "sensor_width")
        sensor_h = get("sensor_height_mm", "sensor_height")
        fx = get("fx", "fl_x")
        hfov_deg = get("fov_horizontal_deg", "fovx", "horizontal_fov")
        hfov_rad = get("fov_horizontal_rad", "camera_angle_x")
        vfov_deg = get("fov_vertical_deg", "fovy", "vertical_fov", "fov")
        vfov_rad = get("fov_vertical_rad", "yfov", "camera_angle_y")
        if fx is not None:
            fy = get("fy", "fl_y", default=fx)
            cam = cls(rw, rh, float(fx), float(fy), float(get("cx", default=rw / 2)), float(get("cy", default=rh / 2)),
                      focal_length_mm=focal, sensor_height_mm=(float(focal) * rh / float(fy)) if focal else None, **kw)
        elif vfov_deg is not None or vfov_rad is not None:
            deg = float(vfov_deg) if vfov_deg is not None else math.degrees(float(vfov_rad))
            cam = cls.from_fov(rw, rh, deg, **kw)
        elif hfov_deg is not None or hfov_rad is not None:
            rad = math.radians(float(hfov_deg)) if hfov_deg is not None else float(hfov_rad)
            if not 0 < rad < math.pi:
                raise InputError(f"camera file {path}: horizontal field of view must be in (0, 180) degrees")
            f = 0.5 * rw / math.tan(rad / 2)
            cam = cls(rw, rh, f, f, rw / 2, rh / 2, **kw)
        elif focal and (sensor_w or sensor_h):
            fit = str(get("sensor_fit", default="auto"))
            sensor = (float(sensor_w or sensor_h), float(sensor_h or sensor_w))
            if fit.lower() == "auto":
                fit = "horizontal" if rw >= rh else "vertical"
            cam = cls.from_focal_length(rw, rh, float(focal), sensor, fit, **kw)
        elif get("projection_opengl", "projection") is not None:
            cam = cls.from_projection(rw, rh, get("projection_opengl", "projection"),
                                      **{k: v for k, v in kw.items() if v is not None})
        else:
            raise InputError(
                f"camera file {path} gives no intrinsics: need intrinsics_px, fov_vertical_deg, "
                f"fov_horizontal_deg, focal_length_mm with a sensor size, or projection_opengl"
            )
        if fx is None:
            pp = get("principal_point")
            if pp is not None:
                cam = replace(cam, cx=float(pp[0]), cy=float(pp[1]))
            else:
                side = max(rw, rh)
                sx, sy = float(get("shift_x", default=0.0)), float(get("shift_y", default=0.0))
                cam = replace(cam, cx=cam.cx - sx * side, cy=cam.cy + sy * side)
        if width is not None and height is not None and (width, height) != (rw, rh):
            cam = cam.scaled(width, height, str(path))
        cam.validate()
        return cam

    # -- derived -------------------------------------------------------------------------------------------
    @property
    def fov_y_deg(self) -> float:
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    def scaled(self, width: int, height: int, source: str = "camera") -> "Camera":
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise InputError(
                f"{source}: camera is for {self.width}x{self.height} but the frame is {width}x{height} "
                f"(a different aspect ratio)"
            )
        log.info("%s: scaling camera from %dx%d to %dx%d", source, self.width, self.height, width, height)
        return replace(self, width=width, height=height, fx=self.fx * sx, fy=self.fy * sy, cx=self.cx * sx,
                       cy=self.cy * sy)

    def overscanned(self, margins: tuple[int, int, int, int], display: tuple[int, int] | None = None) -> "Camera":
        """This camera of the display window, widened by ``margins`` pixels (left, top, right, bottom) to an
        overscan's data window: the same focal lengths and pose, the principal point moved by (left, top).
        ``display``: the display window's size, when this camera is for another size (it is scaled first)."""
        cam = self
        if display is not None and (self.width, self.height) != tuple(display):
            cam = self.scaled(*display)
        left, top, right, bottom = margins
        return replace(cam, width=cam.width + left + right, height=cam.height + top + bottom, cx=cam.cx + left,
                       cy=cam.cy + top)

    def view_to_world(self) -> np.ndarray:
        if self.world_to_view is None:
            return np.eye(4)
        return np.linalg.inv(self.world_to_view)

    def validate(self) -> None:
        if not (self.fx > 0 and self.fy > 0 and math.isfinite(self.fx) and math.isfinite(self.fy)):
            raise InputError(f"camera focal lengths must be positive and finite; got fx={self.fx}, fy={self.fy}")
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise InputError(f"camera principal point must be finite; got cx={self.cx}, cy={self.cy}")
        for name in ("near", "far", "focus_distance", "f_stop", "focal_length_mm", "sensor_height_mm"):
            v = getattr(self, name, None)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"camera {name} must be a positive finite number; got {v!r}")
        if self.world_to_view is not None:
            check_world_to_view(self.world_to_view, "world_to_view")

    def normals_to_view(self, normals: np.ndarray) -> np.ndarray:
        """Rotate world-space normals (H, W, 3) into view space; zero (sky) normals stay zero."""
        if self.world_to_view is None:
            raise InputError(
                "world-space normals need the camera's world-to-camera matrix: give --camera cam.json with "
                "world_to_camera (or camera_to_world), or --normals-space view if the normals already are"
            )
        r = np.asarray(self.world_to_view, dtype=np.float64)[:3, :3].astype(np.float32)
        return np.einsum("ij,hwj->hwi", r, normals[..., :3].astype(np.float32))

    def c2w_array(self) -> np.ndarray:
        """camera_to_world as 16 float32, row-major (for the demo-scene kernel)."""
        return np.ascontiguousarray(self.view_to_world().astype(np.float32).reshape(16))


def _key(k: Any) -> str:
    return str(k).lower().replace("_", "")


def check_world_to_view(m: Any, what: str) -> None:
    """A finite 4x4 rigid transform for column vectors (proper rotation, last row 0 0 0 1), or InputError."""
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise InputError(f"{what} must be a finite 4x4 matrix")
    r = m[:3, :3]
    # a rotation's entries lie in [-1, 1]: larger ones (1e308) are refused before the products could overflow
    if np.abs(r).max() > 1.0 + 1e-3 or not np.allclose(r @ r.T, np.eye(3), atol=1e-3) or np.linalg.det(r) <= 0:
        raise InputError(f"{what}: the rotation part is not a proper rotation (orthonormal, determinant +1); "
                         f"scale, shear or mirroring are not supported")
    if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6):
        raise InputError(f"{what}: the last row must be (0, 0, 0, 1) for column vectors")


def _matrix(m: Any, path: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{shown(path)}: {name} is not a matrix of numbers") from exc
    if a.shape == (16,):
        a = a.reshape(4, 4)
    if a.shape != (4, 4):
        raise InputError(f"{shown(path)}: {name} must be 4x4; got shape {a.shape}")
    return a
