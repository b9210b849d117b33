"""GlarePass against tests/reference/glare.py (float64) in every mode, plus invariants: nothing glares under the
threshold, fog glow keeps the highlights' energy, streaks run along their angle, the pass is culled when off."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.graph import RenderGraph
from clfx.passes.glare import GlarePass, fog_levels, fog_weights, streak_angles
from clfx.settings import GraphicsSettings
from tests.helpers import run_passes
from tests.reference import glare as ref


def _frame(w=72, h=40):
    """A dim textured frame with three lights above the threshold."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    c = np.ones((h, w, 4), np.float32)
    c[..., 0] = 0.3 + 0.2 * np.sin(x / 4.0)
    c[..., 1] = 0.3 + 0.2 * np.cos(y / 3.0)
    c[..., 2] = 0.4
    c[10, 15, :3] = (40.0, 30.0, 20.0)
    c[25:27, 50:52, :3] = (5.0, 9.0, 12.0)
    c[33, 8, :3] = 1.05  # just over the threshold: the soft knee
    return c


def _settings(mode, **kw):
    s = GraphicsSettings()
    s.glare.mode = mode
    for k, v in kw.items():
        setattr(s.glare, k, v)
    return s


def _run(runtime, c, s):
    out, _ = run_passes(runtime, [GlarePass(s)], {"scene_color": c}, outputs=("scene_color",))
    return out["scene_color"]


def _want(c, s):
    h, w = c.shape[:2]
    levels = fog_levels(*GlarePass(s).glare_size(w, h))
    return ref.glare(c, s, streak_angles(s), levels, fog_weights(s.glare.size, len(levels)))


@pytest.mark.parametrize("mode, kw", [("streaks", {"quality": "high"}),
                                      ("streaks", {"streaks": 6, "angle": 20.0, "fade": 0.8}),
                                      ("simple_star", {"quality": "low"}), ("simple_star", {"diagonal": False, "iterations": 2}),
                                      ("ghosts", {}), ("ghosts", {"quality": "high"}), ("fog_glow", {}),
                                      ("fog_glow", {"size": 1.0, "maximum": 10.0, "quality": "high"})])
def test_glare_matches_reference(runtime, mode, kw):
    """Tolerance: 1e-4 relative to the brightest light (float32 sums against float64) on every value."""
    c = _frame()
    s = _settings(mode, **kw)
    got, want = _run(runtime, c, s), _want(c, s)
    assert np.abs(got - want).max() <= 1e-4 * 40, np.abs(got - want).max()
    assert np.abs(got - c)[..., :3].max() > 0.01  # it glared


def test_nothing_glares_under_the_threshold(runtime):
    c = _frame()
    c[..., :3] = np.minimum(c[..., :3], 0.8)
    for mode in ("streaks", "simple_star", "ghosts", "fog_glow"):
        np.testing.assert_allclose(_run(runtime, c, _settings(mode, smoothness=0.0)), c, atol=1e-7)


def test_fog_glow_keeps_the_highlights_energy(runtime):
    c = np.zeros((64, 96, 4), np.float32)
    c[30:34, 40:44, :3] = 11.0  # luma 11: highlights 10 per channel
    out = _run(runtime, c, _settings("fog_glow", smoothness=0.0, size=0.8, quality="high"))
    added = (out - c)[..., :3].sum()
    assert abs(added - 16 * 3 * 10.0) / (16 * 3 * 10.0) < 0.02
    assert (out - c)[5, 5, 0] > 0  # and it reaches far


def test_a_streak_runs_along_its_angle(runtime):
    c = np.zeros((41, 81, 4), np.float32)
    c[20, 40, :3] = 100.0
    out = _run(runtime, c, _settings("streaks", streaks=1, angle=0.0, smoothness=0.0, iterations=2, quality="high"))
    g = (out - c)[..., 0]
    assert g[20, 41:50].min() > 0 and g[20, 30:40].max() == 0  # along +x only
    assert g[:19].max() == 0 and g[22:].max() == 0


def test_glare_is_culled_when_off(runtime):
    g = RenderGraph()
    g.add_input("scene_color", channels=4)
    g.add_pass(GlarePass(GraphicsSettings()))
    g.add_output("scene_color")
    assert "GlarePass" not in [p.name for p in g.compile(runtime, 8, 8).plan.passes]


def test_the_new_effects_have_tune_page_controls():
    """The tune page's schema (made from the settings' fields) has a panel for motion blur, the lens and glare,
    with their choices and ranges; the ST map, a file, is read-only there."""
    from clfx.tune.schema import schema

    doc = schema(GraphicsSettings())
    assert {"Motion blur", "Lens", "Glare"} <= set(doc["groups"])
    fields = {f["name"]: f for f in doc["fields"]}
    for name in ("motion_blur.shutter", "motion_blur.position", "lens.k1", "lens.direction", "glare.mode",
                 "glare.fade"):
        assert name in fields, name
    assert fields["lens.stmap"]["readonly"] and not fields["lens.k1"]["readonly"]
