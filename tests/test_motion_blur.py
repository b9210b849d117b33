"""MotionBlurPass against tests/reference/motion_blur.py (float64), plus invariants: no motion and uniform
colour leave the frame unchanged, a moving line spreads over its streak and no farther, static pixels away from motion keep
their value, a missing motion input is named."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clfx.passes.motion_blur import MotionBlurPass
from clfx.settings import GraphicsSettings
from tests.helpers import pythonpath, run_passes
from tests.reference import motion_blur as ref


def _scene(w=96, h=64):
    """A textured far background (depth 20, still) and a near square (depth 5) moving (9, 4) px a frame; a band
    at the bottom moves (-6, 0) at depth 12."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    color = np.ones((h, w, 4), np.float32)
    color[..., 0] = 0.5 + 0.4 * np.sin(x / 3.0)
    color[..., 1] = ((np.floor(x / 6) + np.floor(y / 6)) % 2).astype(np.float32)
    color[..., 2] = 0.3
    depth = np.full((h, w), 20.0, np.float32)
    motion = np.zeros((h, w, 2), np.float32)
    sq = (x > 30) & (x < 50) & (y > 16) & (y < 36)
    color[sq, :3] = (2.0, 0.2, 0.1)
    depth[sq], motion[sq] = 5.0, (9.0, 4.0)
    band = y > 54
    depth[band], motion[band] = 12.0, (-6.0, 0.0)
    color[band, 2] = 0.8
    return color, depth, motion


def _settings(**kw):
    s = GraphicsSettings()
    s.motion_blur.enabled = True
    for k, v in kw.items():
        setattr(s.motion_blur, k, v)
    return s


def _run(runtime, s, color, depth, motion):
    out, _ = run_passes(runtime, [MotionBlurPass(s)], {"scene_color": color, "depth": depth, "motion": motion},
                        outputs=("scene_color",))
    return out["scene_color"]


@pytest.mark.parametrize("kw", [{}, {"shutter": 1.0, "samples": 9, "max_speed": 12.0},
                                {"min_speed": 6.0, "vector_frames": 0.5}, {"position": "trailing"}])
def test_motion_blur_matches_reference(runtime, kw):
    """Tolerance: 1e-3 on 99.5 % of values (a tap's nearest pixel can round the other way in float32) and 2e-4
    in the mean."""
    color, depth, motion = _scene()
    s = _settings(**kw)
    mb = s.motion_blur
    got = _run(runtime, s, color, depth, motion)
    want = ref.motion_blur(color, depth, motion, mb.scale(), mb.min_speed, mb.max_speed, mb.tile(), mb.samples,
                           trailing=mb.position == "trailing")
    err = np.abs(got - want)
    assert np.mean(err > 1e-3) <= 0.005 and err.mean() <= 2e-4, (err.max(), err.mean())
    assert np.abs(got - color).max() > 0.2  # it blurred


def test_no_motion_and_a_flat_colour_leave_the_frame_unchanged(runtime):
    color, depth, motion = _scene()
    still = _run(runtime, _settings(), color, depth, np.zeros_like(motion))
    assert np.array_equal(still, color)
    flat = np.full_like(color, 0.7)
    moved = _run(runtime, _settings(), flat, depth, motion)
    np.testing.assert_allclose(moved, flat, atol=1e-5)


def _line():
    """A white vertical line at x = 40 of an 80x24 black frame, nearer than the rest, moving 16 px a frame to the
    right (shutter 0.5: an 8 px streak)."""
    w, h = 80, 24
    color = np.zeros((h, w, 4), np.float32)
    color[..., 3] = 1.0
    color[:, 40, :3] = 1.0
    depth = np.full((h, w), 10.0, np.float32)
    depth[:, 40] = 5.0
    motion = np.zeros((h, w, 2), np.float32)
    motion[:, 40] = (16.0, 0.0)
    return color, depth, motion


def test_a_moving_line_spreads_over_its_streak(runtime):
    color, depth, motion = _line()  # centred: 4 px either side
    out = _run(runtime, _settings(samples=32), color, depth, motion)
    row = out[12, :, 0]
    lit = np.nonzero(row > 0.02)[0]
    assert lit.min() >= 35 and lit.max() <= 45 and lit.max() - lit.min() >= 6, lit
    assert row[40] < 0.7 and abs(row[37] - row[43]) < 0.15  # dimmer where it was, spread to both sides alike
    assert np.array_equal(out[:, :20], color[:, :20])  # far from the motion: untouched


def test_motion_blur_without_motion_vectors_names_the_role_and_flag(tmp_path):
    root = Path(__file__).resolve().parents[1]
    target = tmp_path / "demo.png"
    r = subprocess.run([sys.executable, "-c", "import sys; from clfx.cli import main; sys.exit(main())", "demo",
                        "--plain", "--motion-blur", "--size", "32x18", "-o", str(target)],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=pythonpath(root)))
    assert r.returncode == 2 and "motion blur needs motion vectors" in r.stderr and "--motion" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not target.exists()
    # a frame without the motion role: the chain's check names the pass, the role and how to give it
    from clfx.errors import InputError
    from clfx.graph import RenderGraph
    from clfx.passes.configure import configure_render_graph

    with pytest.raises(InputError, match=r"motion blur needs a motion-vector pass.*--motion LAYER"):
        configure_render_graph(RenderGraph(), _settings(), inputs=("scene_color", "depth"))


def test_a_trailing_shutter_streaks_behind_what_moves(runtime):
    color, depth, motion = _line()  # moving right: the 8 px of streak all to the left
    out = _run(runtime, _settings(samples=32, position="trailing"), color, depth, motion)
    lit = np.nonzero(out[12, :, 0] > 0.02)[0]
    assert lit.min() >= 31 and lit.max() <= 41 and lit.min() <= 35, lit
