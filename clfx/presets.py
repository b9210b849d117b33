"""Renderer presets: where each renderer puts the G-buffer and what its values mean (``--preset``).

A preset fills in what the command line leaves unset: channel or layer names, the depth meaning
(``axial``: distance along the view axis, clfx's convention; ``distance``: Euclidean distance from the
camera, converted with the camera; ``inverse``: 1/Z as Nuke's ScanlineRender writes it), the normals' space,
and whether the camera is read from the image header. Explicit flags always win.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from clfx.camera import CAMERA_WAYS, Camera
from clfx.errors import InputError, SettingsError, did_you_mean

DEPTH_MEANINGS = ("axial", "distance", "inverse")


@dataclass(frozen=True)
class RendererPreset:
    name: str
    description: str
    color: str | None = None
    depth: str | None = None
    normals: str | None = None
    mask: str | None = None
    ids: str | None = None
    depth_meaning: str = "axial"
    normals_space: str = "auto"
    camera_from_header: bool = False

    def with_overrides(self, **kw) -> "RendererPreset":
        return replace(self, **{k: v for k, v in kw.items() if v is not None})


PRESETS = {
    "generic": RendererPreset("generic", "channels found by name; depth axial; normals space by layer name; camera "
                              "from the header when it has one", camera_from_header=True),
    "blender": RendererPreset("blender", "Cycles/EEVEE multilayer EXR: ViewLayer.Combined, .Depth.Z (axial, sky "
                              "1e10), .Normal (world), .IndexOB; no camera in the file: give --camera",
                              normals_space="world"),
    "arnold": RendererPreset("arnold", "RGBA, Z (axial), N (world); camera from worldToCamera/worldToNDC or "
                             "CameraFov in the header", depth="Z", normals="N", normals_space="world",
                             camera_from_header=True),
    "vray": RendererPreset("vray", "RGBA, Z, normals.XYZ (V-Ray's camera space: y down, z forward); camera from "
                           "worldtocamera (or cameraTransform) and cameraFov in the header", normals="normals",
                           camera_from_header=True),
    "nuke": RendererPreset("nuke", "ScanlineRender: rgba, depth.Z as 1/Z, N (world) when written; camera from the "
                           "header when present", depth="depth.Z", depth_meaning="inverse", camera_from_header=True),
}


def get_preset(name: str | None) -> RendererPreset:
    if name is None:
        return PRESETS["generic"]
    try:
        return PRESETS[name.lower()]
    except KeyError:
        raise SettingsError(f"unknown renderer preset {name!r}{did_you_mean(name, list(PRESETS))}; choose from "
                            f"{', '.join(PRESETS)}") from None


def convert_depth(depth: np.ndarray, meaning: str, camera: Camera | None, where: str = "depth") -> np.ndarray:
    """Depth in clfx's convention (axial, sky = inf) from ``meaning``; non-finite or <= 0 stays sky."""
    d = np.asarray(depth, np.float32)
    if meaning == "axial":
        return d
    if meaning == "inverse":
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(np.isfinite(d) & (d > 0), 1.0 / d, np.inf)
        return out.astype(np.float32)
    if meaning == "distance":
        if camera is None:
            raise InputError(f"{where}: depth as distance from the camera needs the camera to convert it to axial "
                             f"depth: {CAMERA_WAYS}")
        h, w = d.shape
        y, x = np.mgrid[0:h, 0:w]
        ray = np.sqrt(((x + 0.5 - camera.cx) / camera.fx) ** 2 + ((y + 0.5 - camera.cy) / camera.fy) ** 2 + 1.0)
        return (d / ray).astype(np.float32)
    raise SettingsError(f"depth meaning must be one of {', '.join(DEPTH_MEANINGS)}; got {meaning!r}")
