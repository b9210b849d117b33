"""The separable bilateral blurs (bilateral_separable): each of SsaoBlurPass, SsgiBlurPass and SsrBlurPass as a
row pass then a column pass, against the NumPy reference of the same approximation, at full and half
resolution - the edge blur (bilateral_edges, the default: weights between neighbours, multiplied along the way)
and the centre-weighted one. The depth-step invariant runs on the blurs in tests/test_ssao.py."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.passes.bilateral import SsaoBlurPass, SsgiBlurPass, SsrBlurPass
from clfx.settings import GraphicsSettings
from tests.helpers import run_passes
from tests.reference import screen_space as ref
from tests.test_ssao import demo_gbuffer


def _settings(**kw):
    s = GraphicsSettings(ssao_enabled=True, ssgi_enabled=True, ssr_enabled=True, bilateral_separable=True,
                         bilateral_edges=False)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _blur_case(runtime, which, seed, **settings):
    """A blur pass on the demo G-buffer at 45x29 and a random raw buffer for it (full or half resolution)."""
    w, h = 45, 29
    gb, _ = demo_gbuffer(runtime, w, h)
    rng = np.random.default_rng(seed)
    half = which in ("ssao-half", "ssgi")
    sh, sw = ((h + 1) // 2, (w + 1) // 2) if half else (h, w)
    if which.startswith("ssao"):
        s = _settings(ssao_blur_radius=3, ssao_half_resolution=half, **settings)
        raw = rng.uniform(0.2, 1.0, (sh, sw)).astype(np.float32)
        case = SsaoBlurPass(s), "ssao_raw", "ssao", dict(normal_pow=8, mode=0), 2e-3  # float16 storage
    else:
        s = _settings(**settings)
        raw = rng.uniform(0, 2, (sh, sw, 4)).astype(np.float32)
        if which == "ssgi":
            case = SsgiBlurPass(s), "ssgi_raw", "ssgi", dict(normal_pow=8, mode=1), 1e-5
        else:
            raw[..., 3] = rng.uniform(0, 1, (sh, sw)) * (rng.uniform(size=(sh, sw)) > 0.3)
            case = SsrBlurPass(s), "ssr_raw", "ssr", dict(depth_k=0.05, depth_hard=True, normal_pow=16, mode=2), 1e-5
    return gb, raw, case


@pytest.mark.parametrize("which", ["ssao", "ssao-half", "ssgi", "ssr"])
def test_separable_blurs_match_the_reference(runtime, which):
    gb, raw, (p, src, dst, kw, tol) = _blur_case(runtime, which, 7)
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


@pytest.mark.parametrize("which", ["ssao", "ssao-half", "ssgi", "ssr"])
def test_edge_blurs_match_the_reference(runtime, which):
    """The edge blur against its NumPy reference (edges stored as float16 there too; tolerance: an edge whose
    float32 value lies next to a float16 rounding boundary may round one step (2^-11 relative) the other way,
    and SSAO's values and rows are stored as float16), and against the centre-weighted blur it
    replaces: near it on a smooth surface, but a different filter (the test tells them apart)."""
    gb, raw, (p, src, dst, kw, tol) = _blur_case(runtime, which, 11, bilateral_edges=True)
    dtypes = {"ssao_raw": "float16"} if which.startswith("ssao") else None
    out, plan = run_passes(runtime, [p], {"depth": gb["depth"], "normals": gb["normals"], src: raw}, outputs=(dst,),
                           dtypes=dtypes)
    assert [st.kernel_name for st in plan.plan.steps] == ["bilateral_edge_weights", "bilateral_edge_rows",
                                                          "bilateral_edge_cols"]
    want = ref.bilateral_edges(raw.astype(np.float64), gb["depth"], gb["normals"], p.radius(), **kw)
    np.testing.assert_allclose(out[dst].astype(np.float64), want, rtol=1e-3, atol=max(tol, 1e-4))
    centre = ref.bilateral_separable(raw.astype(np.float64), gb["depth"], gb["normals"], p.radius(), **kw)
    assert np.abs(want - centre).max() > 1e-3


def test_edge_blur_edges_and_invariants(runtime):
    """The edges: in [0, 1], 1 between equal neighbours, 0 into the sky and at the frame's end; a constant image
    stays constant (the weights are normalised), and a value behind a depth step never leaks across it."""
    w, h = 45, 29
    gb, _ = demo_gbuffer(runtime, w, h)
    ex, ey, sky = ref.bilateral_edge_weights(h, w, gb["depth"], gb["normals"])
    assert ex.min() >= 0 and ex.max() <= 1 and ey.min() >= 0 and ey.max() <= 1
    assert np.all(ex[:, -1] == 0) and np.all(ey[-1] == 0)
    assert np.all(ex[:, :-1][sky[:, 1:]] == 0)
    s = _settings(ssao_blur_radius=4, bilateral_edges=True)
    flat = np.full((h, w), 0.625, np.float32)
    out, _ = run_passes(runtime, [SsaoBlurPass(s)], {"depth": gb["depth"], "normals": gb["normals"], "ssao_raw": flat},
                        outputs=("ssao",), dtypes={"ssao_raw": "float16"})
    np.testing.assert_allclose(out["ssao"], 0.625, atol=1e-3)
    # a depth step: the near half 1, the far half 0; no far pixel takes anything from the near half
    depth = np.where(np.arange(w)[None, :] < w // 2, 2.0, 6.0).astype(np.float32) * np.ones((h, 1), np.float32)
    normals = np.zeros((h, w, 4), np.float32)
    normals[..., 2] = 1.0
    val = np.where(np.arange(w)[None, :] < w // 2, 1.0, 0.0).astype(np.float32) * np.ones((h, 1), np.float32)
    out, _ = run_passes(runtime, [SsaoBlurPass(s)], {"depth": depth, "normals": normals, "ssao_raw": val},
                        outputs=("ssao",), dtypes={"ssao_raw": "float16"})
    assert np.all(out["ssao"][:, w // 2:] == 0) and np.all(out["ssao"][:, :w // 2] == 1)

