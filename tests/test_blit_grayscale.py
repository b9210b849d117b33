"""BlitPass (copy, bilinear resample, format change) and ComputeGrayscalePass vs NumPy references."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.passes import BlitPass, ComputeGrayscalePass
from tests.helpers import ramp_image, run_passes
from tests.reference import image as ref


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_blit_copy_is_exact(runtime, dtype):
    img = ramp_image(37, 23, hi=1e4)
    img[3, 4] = [np.inf, -np.inf, np.nan, 0.0]
    out, _ = run_passes(runtime, [BlitPass(dtype=dtype)], {"input": img}, dtypes={"input": dtype})
    want = img.astype(np.float16) if dtype == "float16" else img
    np.testing.assert_array_equal(out["output"], want)  # NaN == NaN for assert_array_equal


@pytest.mark.parametrize("size", [(19, 12), (74, 46), (5, 31), (1, 1)])
def test_blit_resample_matches_bilinear_reference(runtime, size):
    img = ramp_image(37, 23, hi=10.0)
    out, _ = run_passes(runtime, [BlitPass(size=size)], {"input": img})
    want = ref.bilinear_resample(img, *size)
    assert out["output"].shape == (size[1], size[0], 4)
    # float32 tap positions and weights (error ~2^-23 x coordinate) times neighbour differences up to ~10
    np.testing.assert_allclose(out["output"], want, rtol=1e-5, atol=1e-5)


def test_blit_format_change(runtime):
    img = ramp_image(37, 23, hi=100.0)
    out, _ = run_passes(runtime, [BlitPass(dtype="float16")], {"input": img})
    # float32 -> float16 storage rounds to nearest even, exactly like NumPy
    np.testing.assert_array_equal(out["output"], img.astype(np.float16))
    grey = img[..., 0]
    out, _ = run_passes(runtime, [BlitPass(channels=4)], {"input": grey})
    np.testing.assert_array_equal(out["output"][..., :3], np.repeat(grey[..., None], 3, axis=-1))
    np.testing.assert_array_equal(out["output"][..., 3], 1.0)
    out, _ = run_passes(runtime, [BlitPass(channels=1)], {"input": img})
    np.testing.assert_array_equal(out["output"], img[..., 0])
    out, _ = run_passes(runtime, [BlitPass(channels=2, dtype="float16")], {"input": img})
    np.testing.assert_array_equal(out["output"], img[..., :2].astype(np.float16))


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_grayscale_is_rec709(runtime, dtype):
    img = ramp_image(37, 23, hi=4.0)
    out, _ = run_passes(runtime, [ComputeGrayscalePass(dtype=dtype)], {"input": img}, dtypes={"input": dtype})
    src = img.astype(np.float16).astype(np.float64) if dtype == "float16" else img.astype(np.float64)
    want = ref.grayscale(src)
    tol = 2e-3 if dtype == "float16" else 1e-6  # half output: 2^-11 relative over values up to 4
    np.testing.assert_allclose(out["output"], want, rtol=tol, atol=1e-6)
    np.testing.assert_array_equal(out["output"][..., 3], src[..., 3].astype(out["output"].dtype))
    assert np.all(out["output"][..., 0] == out["output"][..., 1])
