"""Write clfx camera sidecars (docs/processing.md: "Camera sidecar") for every frame of a Blender animation.

Run inside Blender, with the scene to export open:

    blender -b shot.blend --python tools/export_camera_blender.py -- --out cams/cam_%04d.json [--camera NAME]
            [--frames 1001-1100]

or from Blender's text editor / Python console with ``main(["--out", "//cams/cam_%04d.json"])``. One JSON file
per frame (``%04d`` is replaced by the frame number; a path without a token gets one file for the current
frame). Each file holds the render resolution, intrinsics in pixels, focal length and sensor (with the
sensor fit Blender used), lens shift, clip range, world_to_camera and camera_to_world (row by row, column
vectors, Blender/OpenGL camera looking down -Z), and f-stop and focus distance when depth of field is on.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

SCHEMA = "clfx-camera/1"


def _matrix_rows(m) -> list[list[float]]:
    return [[float(m[r][c]) for c in range(4)] for r in range(4)]


def _invert_rigid(rows: list[list[float]]) -> list[list[float]]:
    """Inverse of a rotation + translation (camera_to_world with unit scale) without numpy."""
    r = [[rows[i][j] for j in range(3)] for i in range(3)]
    t = [rows[i][3] for i in range(3)]
    rt = [[r[j][i] for j in range(3)] for i in range(3)]
    ti = [-sum(rt[i][k] * t[k] for k in range(3)) for i in range(3)]
    return [rt[0] + [ti[0]], rt[1] + [ti[1]], rt[2] + [ti[2]], [0.0, 0.0, 0.0, 1.0]]


def camera_record(scene, cam_obj, frame: int) -> dict:
    """The sidecar of ``cam_obj`` at ``frame`` (the scene must already be at that frame)."""
    render = scene.render
    scale = render.resolution_percentage / 100.0
    w = int(round(render.resolution_x * scale))
    h = int(round(render.resolution_y * scale))
    aspect = (render.pixel_aspect_x / render.pixel_aspect_y) if render.pixel_aspect_y else 1.0
    cam = cam_obj.data
    if cam.type != "PERSP":
        raise ValueError(f"camera {cam_obj.name} is {cam.type}; clfx sidecars describe perspective cameras")
    fit = cam.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if w * aspect >= h else "VERTICAL"
    if fit == "HORIZONTAL":
        sensor_w = cam.sensor_width
        fx = cam.lens / sensor_w * w
        fy = fx * aspect
        sensor_h = sensor_w * h / (w * aspect)
    else:
        sensor_h = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
        fy = cam.lens / sensor_h * h
        fx = fy / aspect
        sensor_w = sensor_h * w * aspect / h
    side = max(w, h)
    cx = w / 2.0 - cam.shift_x * side
    cy = h / 2.0 + cam.shift_y * side
    c2w = _matrix_rows(cam_obj.matrix_world.normalized())
    rec = {
        "schema": SCHEMA,
        "frame": frame,
        "fps": scene.render.fps / scene.render.fps_base,
        "camera": cam_obj.name,
        "resolution": [w, h],
        "pixel_aspect": aspect,
        "convention": "blender",
        "focal_length_mm": cam.lens,
        "sensor_width_mm": sensor_w,
        "sensor_height_mm": sensor_h,
        "sensor_fit": fit,
        "shift_x": cam.shift_x,
        "shift_y": cam.shift_y,
        "intrinsics_px": {"fx": fx, "fy": fy, "cx": cx, "cy": cy},
        "fov_horizontal_deg": math.degrees(2 * math.atan(0.5 * w / fx)),
        "fov_vertical_deg": math.degrees(2 * math.atan(0.5 * h / fy)),
        "clip_start": cam.clip_start,
        "clip_end": cam.clip_end,
        "camera_to_world": c2w,
        "world_to_camera": _invert_rigid(c2w),
    }
    if cam.dof.use_dof:
        focus = cam.dof.focus_distance
        if cam.dof.focus_object is not None:
            loc = cam.dof.focus_object.matrix_world.translation
            w2c = rec["world_to_camera"]
            focus = -sum(w2c[2][k] * loc[k] for k in range(3)) - w2c[2][3]  # view depth of the focus object
        rec["f_stop"] = cam.dof.aperture_fstop
        rec["focus_distance"] = focus
    return rec


def export(bpy, out: str, frames: list[int] | None = None, camera_name: str | None = None) -> list[str]:
    scene = bpy.context.scene
    cam_obj = bpy.data.objects[camera_name] if camera_name else scene.camera
    if cam_obj is None:
        raise ValueError("the scene has no active camera; pass --camera NAME")
    out = bpy.path.abspath(out) if hasattr(bpy, "path") else out
    if frames is None:
        frames = list(range(scene.frame_start, scene.frame_end + 1, scene.frame_step)) if "%" in out \
            else [scene.frame_current]
    written = []
    current = scene.frame_current
    try:
        for f in frames:
            scene.frame_set(f)
            path = out % f if "%" in out else out
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            tmp = f"{path}.tmp"
            with open(tmp, "w") as fh:
                json.dump(camera_record(scene, cam_obj, f), fh, indent=2)
            os.replace(tmp, path)
            written.append(path)
    finally:
        scene.frame_set(current)
    return written


def _frames(spec: str | None) -> list[int] | None:
    if not spec:
        return None
    out: list[int] = []
    for part in spec.split(","):
        step = 1
        if "x" in part:
            part, s = part.split("x")
            step = int(s)
        if "-" in part[1:]:
            a, b = part.split("-", 1) if not part.startswith("-") else ("-" + part[1:].split("-", 1)[0],
                                                                         part[1:].split("-", 1)[1])
            out += list(range(int(a), int(b) + 1, step))
        else:
            out.append(int(part))
    return out


def main(argv: list[str] | None = None) -> list[str]:
    import bpy  # noqa: PLC0415 - only inside Blender

    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="export_camera_blender.py", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="cams/cam_%%04d.json (one file per frame) or a single path")
    ap.add_argument("--camera", default=None, help="camera object name (default: the scene camera)")
    ap.add_argument("--frames", default=None, help="1001-1100, 1-100x2 or 3,4,10-20 (default: the scene range)")
    a = ap.parse_args(argv)
    written = export(bpy, a.out, _frames(a.frames), a.camera)
    print(f"clfx: wrote {len(written)} camera file(s), first {written[0] if written else '-'}")
    return written


if __name__ == "__main__":
    main()
