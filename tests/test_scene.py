"""The built-in demo scene: G-buffer against the analytic scene, and the end-to-end demo chain."""
from __future__ import annotations

import numpy as np

from clfx.passes.demo_scene import DEMO_SELECTED_ID, DemoScenePass, demo_camera
from clfx.pipeline import FrameProcessor
from clfx.graph import RenderGraph
from clfx.settings import GraphicsSettings


def _render(runtime, w, h):
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals", "selection_mask", "object_id"):
        g.add_output(n)
    return g.compile(runtime, w, h).execute()


def test_gbuffer_matches_the_analytic_scene(runtime):
    w, h = 161, 91
    out = _render(runtime, w, h)
    cam = demo_camera(w, h)
    c2w = cam.view_to_world()
    depth, normals, ids = out["depth"], out["normals"], out["object_id"]
    floor = ids == 1
    assert floor.sum() > 500
    # every floor pixel's depth is the camera-axis distance to the plane y = 0 along its pixel-centre ray
    jj, ii = np.nonzero(floor)
    rays = np.stack([(ii + 0.5 - cam.cx) / cam.fx, -(jj + 0.5 - cam.cy) / cam.fy, -np.ones_like(ii, float)], -1)
    dw = rays @ c2w[:3, :3].T
    t = -c2w[1, 3] / dw[:, 1]
    np.testing.assert_allclose(depth[floor], t, rtol=1e-4)
    # floor normal (0, 1, 0) in world space, rotated into view space
    np.testing.assert_allclose(normals[floor][:, :3], np.tile(cam.world_to_view[:3, 1], (floor.sum(), 1)), atol=1e-5)
    hit = ids > 0
    np.testing.assert_allclose(np.linalg.norm(normals[hit][:, :3], axis=-1), 1.0, atol=1e-4)
    assert np.all(depth[~hit] >= 1e9) and np.all(normals[~hit] == 0) and (~hit).sum() > 0  # sky above the walls
    # near / mid / far content, one emissive object far above 1, a non-empty selection on one object only
    d = depth[hit]
    assert d.min() < 5 and np.median(d) > 5 and d.max() > 15
    assert out["scene_color"][..., :3].max() >= 20
    sel = out["selection_mask"] > 0.5
    assert sel.sum() > 50 and np.all(ids[sel] == DEMO_SELECTED_ID)
    np.testing.assert_array_equal(out["scene_color"][..., 3], 1.0)


def test_demo_chain_is_deterministic_and_in_range(runtime):
    proc = FrameProcessor(runtime, GraphicsSettings())
    a = proc.demo(96, 54, frame=3).image
    b = proc.demo(96, 54, frame=3).image
    np.testing.assert_array_equal(a, b)
    assert a.min() >= 0 and a.max() <= 1 and a[..., :3].std() > 0.1


def test_objects_have_their_documented_albedo_and_place(runtime):
    """Per object id, the albedo the scene documents, and each box's depth range; NVIDIA's OpenCL once read
    the scene's __constant float3 tables with another stride (wrong colours and boxes) while PoCL was right."""
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("albedo", "object_id", "depth", "reflectivity"):
        g.add_output(n)
    out = g.compile(runtime, 320, 180).execute()
    ids, alb = out["object_id"], out["albedo"][..., :3]
    table = {2: (0.75, 0.12, 0.08), 3: (0.12, 0.6, 0.18), 4: (0.75, 0.73, 0.7), 10: (0.15, 0.3, 0.85),
             11: (0.8, 0.78, 0.72), 12: (0.85, 0.7, 0.2), 13: (1.0, 1.0, 1.0), 20: (0.85, 0.45, 0.15),
             21: (0.5, 0.5, 0.55)}
    for oid, rgb in table.items():
        m = ids == oid
        assert m.sum() > 20, oid
        np.testing.assert_allclose(alb[m], np.broadcast_to(rgb, (m.sum(), 3)), atol=1e-6, err_msg=str(oid))
    np.testing.assert_allclose(out["reflectivity"][ids == 1], 0.5)
    np.testing.assert_allclose(out["reflectivity"][ids == 10], 0.15)
    # the orange box spans z in [-7.1, -5.9] in world space: its view depths sit in a narrow band
    cam = demo_camera(320, 180)
    eye_z = cam.view_to_world()[2, 3]
    box = out["depth"][ids == 20]
    assert box.min() > (eye_z + 5.9) * 0.95 and box.max() < (eye_z + 7.1) * 1.1
