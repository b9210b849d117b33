"""The separable bilateral blurs (bilateral_separable): each of SsaoBlurPass, SsgiBlurPass and SsrBlurPass as a
row pass then a column pass, against the NumPy reference of the same approximation, at full and half
resolution. The depth-step invariant runs on both blurs in tests/test_ssao.py."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.passes.bilateral import SsaoBlurPass, SsgiBlurPass, SsrBlurPass
from clfx.settings import GraphicsSettings
from tests.helpers import run_passes
from tests.reference import screen_space as ref
from tests.test_ssao import demo_gbuffer


def _settings(**kw):
    s = GraphicsSettings(ssao_enabled=True, ssgi_enabled=True, ssr_enabled=True, bilateral_separable=True)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


@pytest.mark.parametrize("which", ["ssao", "ssao-half", "ssgi", "ssr"])
def test_separable_blurs_match_the_reference(runtime, which):
    w, h = 45, 29
    gb, _ = demo_gbuffer(runtime, w, h)
    rng = np.random.default_rng(7)
    half = which in ("ssao-half", "ssgi")
    sh, sw = ((h + 1) // 2, (w + 1) // 2) if half else (h, w)
    if which.startswith("ssao"):
        s = _settings(ssao_blur_radius=3, ssao_half_resolution=half)
        raw = rng.uniform(0.2, 1.0, (sh, sw)).astype(np.float32)
        p, src, dst, kw, tol = SsaoBlurPass(s), "ssao_raw", "ssao", dict(normal_pow=8, mode=0), 2e-3  # float16
    elif which == "ssgi":
        s = _settings()
        raw = rng.uniform(0, 2, (sh, sw, 4)).astype(np.float32)
        p, src, dst, kw, tol = SsgiBlurPass(s), "ssgi_raw", "ssgi", dict(normal_pow=8, mode=1), 1e-5
    else:
        s = _settings()
        raw = rng.uniform(0, 2, (sh, sw, 4)).astype(np.float32)
        raw[..., 3] = rng.uniform(0, 1, (sh, sw)) * (rng.uniform(size=(sh, sw)) > 0.3)
        p, src, dst, kw, tol = SsrBlurPass(s), "ssr_raw", "ssr", dict(depth_k=0.05, depth_hard=True, normal_pow=16,
                                                                      mode=2), 1e-5
    dtypes = {"ssao_raw": "float16"} if which.startswith("ssao") else None
    out, plan = run_passes(runtime, [p], {"depth": gb["depth"], "normals": gb["normals"], src: raw}, outputs=(dst,),
                           dtypes=dtypes)
    extents = [(st.kernel_name, int(dict(st.args)["radius_x"].value[0]), int(dict(st.args)["radius_y"].value[0]))
               for st in plan.plan.steps[1:]]
    assert extents == [("bilateral_blur", p.radius(), 0), ("bilateral_blur", 0, p.radius())]  # a row, then a column
    radius = p.radius()
    want = ref.bilateral_separable(raw.astype(np.float64), gb["depth"], gb["normals"], radius, **kw)
    np.testing.assert_allclose(out[dst].astype(np.float64), want, rtol=1e-5, atol=tol)
    square = ref.bilateral(raw.astype(np.float64), gb["depth"], gb["normals"], radius, **kw)
    assert np.abs(want - square).max() > 1e-4  # an approximation: the test can tell the two apart

