"""tools/export_camera_blender.py with a stand-in for Blender's bpy; its files load with Camera.from_json."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from clfx.camera import Camera
from tests.conftest import shared_file

TOOL = Path(__file__).resolve().parent.parent / "tools" / "export_camera_blender.py"


def _load_tool():
    spec = importlib.util.spec_from_file_location("export_camera_blender", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class _Matrix(list):
    def normalized(self):
        return self

    @property
    def translation(self):
        return [self[0][3], self[1][3], self[2][3]]


def _fake_bpy(c2w_of_frame, dof=False):
    cam_data = SimpleNamespace(type="PERSP", lens=35.0, sensor_width=36.0, sensor_height=24.0, sensor_fit="AUTO",
                               shift_x=0.0, shift_y=0.0, clip_start=0.05, clip_end=100.0,
                               dof=SimpleNamespace(use_dof=dof, focus_distance=3.5, focus_object=None,
                                                   aperture_fstop=2.8))
    cam_obj = SimpleNamespace(name="Camera", data=cam_data, matrix_world=None)
    scene = SimpleNamespace(
        render=SimpleNamespace(resolution_x=64, resolution_y=48, resolution_percentage=100, pixel_aspect_x=1.0,
                               pixel_aspect_y=1.0, fps=24, fps_base=1.0),
        frame_start=1, frame_end=3, frame_step=1, frame_current=1, camera=cam_obj)

    def frame_set(f):
        scene.frame_current = f
        cam_obj.matrix_world = _Matrix(c2w_of_frame(f).tolist())

    scene.frame_set = frame_set
    frame_set(1)
    return SimpleNamespace(context=SimpleNamespace(scene=scene), data=SimpleNamespace(objects={"Camera": cam_obj}),
                           path=SimpleNamespace(abspath=lambda p: p))


def test_export_matches_the_blender_small_camera(tmp_path):
    ref = json.loads(shared_file("blender-small", "camera.json").read_text())
    c2w = np.array(ref["camera_to_world"])
    bpy = _fake_bpy(lambda f: c2w + np.array([[0, 0, 0, 0.1 * (f - 1)], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]),
                    dof=True)
    tool = _load_tool()
    written = tool.export(bpy, str(tmp_path / "cam_%04d.json"))
    assert [Path(p).name for p in written] == ["cam_0001.json", "cam_0002.json", "cam_0003.json"]
    rec = json.loads(Path(written[0]).read_text())
    for k in ("fx", "fy", "cx", "cy"):
        assert rec["intrinsics_px"][k] == pytest.approx(ref["intrinsics_px"][k], rel=1e-9)
    assert rec["fov_vertical_deg"] == pytest.approx(ref["fov_vertical_deg"], rel=1e-9)
    np.testing.assert_allclose(rec["world_to_camera"], ref["world_to_camera"], atol=1e-9)
    assert rec["f_stop"] == 2.8 and rec["focus_distance"] == 3.5
    cams = [Camera.from_json(p) for p in written]
    assert cams[0].fx == pytest.approx(62.2222, rel=1e-5) and cams[0].f_stop == 2.8
    assert cams[0].focus_distance == 3.5
    # the camera moves 0.1 m along world x per frame: the view matrices differ by exactly that
    np.testing.assert_allclose(np.linalg.inv(cams[2].world_to_view)[0, 3] - np.linalg.inv(cams[0].world_to_view)[0, 3],
                               0.2, atol=1e-9)
    assert bpy.context.scene.frame_current == 1  # the scene is left at its frame


def test_other_tools_spellings_load():
    import tempfile

    c2w = np.eye(4)
    c2w[:3, 3] = (1, 2, 3)
    cases = [
        {"w": 40, "h": 30, "fl_x": 50.0, "fl_y": 50.0, "cx": 20.0, "cy": 15.0, "transform_matrix": c2w.tolist()},
        {"resolution": [40, 30], "camera_angle_x": 2 * np.arctan(20 / 50.0), "transform_matrix": c2w.tolist()},
        {"resolution": [40, 30], "focalLength": 50.0 * 36 / 40, "sensorWidth": 36, "sensor_fit": "HORIZONTAL",
         "cameraToWorld": c2w.tolist()},
        {"resolution": [40, 30], "fovy": np.degrees(2 * np.arctan(15 / 50.0)), "worldToCamera": np.linalg.inv(c2w).tolist()},
    ]
    for data in cases:
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
            json.dump(data, fh)
        cam = Camera.from_json(fh.name)
        assert cam.fx == pytest.approx(50.0, rel=1e-6) and (cam.cx, cam.cy) == pytest.approx((20, 15)), data
        np.testing.assert_allclose(np.linalg.inv(cam.world_to_view)[:3, 3], (1, 2, 3), atol=1e-9)
    # OpenCV convention: +Z forward, +Y down
    cv = np.diag([1.0, -1.0, -1.0, 1.0]) @ np.linalg.inv(c2w)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump({"resolution": [40, 30], "fovy": 40, "convention": "opencv", "w2c": cv.tolist()}, fh)
    np.testing.assert_allclose(Camera.from_json(fh.name).world_to_view, np.linalg.inv(c2w), atol=1e-9)
