"""The built-in demo scene: G-buffer against the analytic scene, and the end-to-end demo chain."""
from __future__ import annotations

import numpy as np

from clfx.passes.demo import DEMO_SELECTED_ID, DemoScenePass, demo_camera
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
