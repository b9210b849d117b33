"""tools/quality.py end to end at a tiny size (the README's numbers come from it at 640x360), and its metrics."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_quality_tool_scores_every_pass(tmp_path):
    pytest.importorskip("flip_evaluator", reason="FLIP needs clfx[quality] (in clfx[test])")
    out = tmp_path / "q.json"
    r = subprocess.run([sys.executable, "-m", "tools.quality", "--size", "64x36", "--json", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "| SSAO (bitmask) | Pearson r" in r.stdout and "| DoF f/1.8 |" in r.stdout
    demo = json.loads(out.read_text())["demo"]
    assert demo["ao"]["mae"] < demo["ao"]["baseline_mae"]  # GTAO is closer to the reference than no AO
    assert demo["ssgi"]["mae"] < demo["ssgi"]["baseline_mae"]
    assert 0.0 <= demo["ssr"]["coverage"] <= 1.0 and demo["ssr"]["radiance_mae"] <= demo["ssr"]["baseline_radiance_mae"]
    for v in demo["dof"].values():
        # at 64x36 most circles of confusion are under a pixel: DoF may only tie with the sharp image
        assert v["psnr"] >= v["baseline_psnr"] - 0.05
    # what the eye sees: FLIP of every pass (0 = identical; the error maps are among --images) and SSGI's noise
    for key in ("ao", "ssgi", "ssr"):
        assert 0.0 < demo[key]["flip"]["ldr_flip"] < 1.0, key
    assert 0.0 < demo["ssgi"]["flip"]["hdr_flip"] < 1.0 and 0.0 <= demo["dof"]["f/0.5"]["flip"]["ldr_flip"] < 1.0
    assert "| SSGI | LDR-FLIP / HDR-FLIP |" in r.stdout and "flat-region noise" in r.stdout
    half = json.loads(out.read_text())["half_resolution"]
    assert "clfx, half resolution" in r.stdout
    # (at 64x36 half-resolution AO is a 32x18 image: worse than none, so only its presence is checked here;
    # the README's table is at 640x360)
    assert 0.0 <= half["ao"]["mae"] <= 1.0 and set(half["dof"]) == set(demo["dof"])
    assert half["ssr"]["radiance_mae"] <= half["ssr"]["baseline_radiance_mae"]


def test_metrics():
    pytest.importorskip("flip_evaluator", reason="FLIP needs clfx[quality] (in clfx[test])")
    sys.path.insert(0, str(ROOT))
    from tools.quality import flat_noise, flip_scores, halo_region, pearson, psnr

    rng = np.random.default_rng(1)
    flat = np.full((64, 64, 3), 0.5)
    noisy = flat * (1 + 0.2 * rng.standard_normal((64, 64, 1)))
    ids = np.ones((64, 64))
    n = flat_noise(noisy, flat, ids)
    assert n["reference"] == 0.0 and 0.15 < n["clfx"] < 0.25 and n["pixels"] > 1000  # the relative std, ~0.2
    assert flip_scores(flat, flat)["ldr_flip"] == 0.0 and flip_scores(flat, np.clip(noisy, 0, 1))["ldr_flip"] > 0.05

    a = np.arange(10.0)
    assert pearson(a, 2 * a + 1) == 1.0 and abs(pearson(a, -a) + 1.0) < 1e-12
    assert psnr(np.zeros(4), np.full(4, 0.1)) == 20.0
    depth = np.full((20, 20), 10.0)
    depth[:, :5] = 2.0  # a near object on the left
    halo = halo_region(depth, radius_px=3, gap=1.0)
    assert halo[:, 5:8].all() and not halo[:, 9:].any() and not halo[:, :5].any()


def test_the_overscan_margins_and_their_crop():
    """tools/quality.py --overscan: a 1.5x frame around the demo frame and the centre of every capture (full and
    half resolution) cut back out of it."""
    from tools.quality import _display, _margins

    m = _margins(64, 36, 1.5)
    assert m == (16, 8, 16, 8)  # (multiples of 4)
    full = np.arange(52 * 96).reshape(52, 96)
    np.testing.assert_array_equal(_display(full, m, 64, 36), full[8:44, 16:80])
    half = full[::2, ::2]  # (26, 48): a half-resolution capture of the same canvas
    np.testing.assert_array_equal(_display(half, m, 64, 36), full[8:44:2, 16:80:2])
    assert _margins(64, 36, 1.0) == (0, 0, 0, 0) and _display(full, (0, 0, 0, 0), 96, 54) is not None
