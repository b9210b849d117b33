"""The executor: arguments checked against kernel signatures, re-binding without rebuilding, programs cached
by source hash, transfers that stay in flight until the frame completes, OpenCL errors as DeviceError."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.errors import DeviceError, GraphError
from clfx.graph import F32, I32, Buf, Out, RenderGraph, Step
from clfx.pipeline import FrameProcessor
from clfx.settings import GraphicsSettings
from tests.helpers import ADD_SOURCE, AddPass


class _AddArgs(AddPass):
    """AddPass with the test's own argument mapping (to break it on purpose)."""

    def __init__(self, make_args) -> None:
        super().__init__("x", "x", "out", name="Broken")
        self.make_args = make_args

    def steps(self, ctx):
        return [Step("add_images", ctx.grid(), self.make_args(ctx), source=ADD_SOURCE, source_name="add_images.cl")]


def _good(ctx) -> dict:
    return {"a": Buf("x"), "b": Buf("x"), "out": Out("out"), "w": I32(ctx.width), "h": I32(ctx.height)}


def _compile(runtime, make_args):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(_AddArgs(make_args))
    g.add_output("out")
    return g.compile(runtime, 4, 2)


@pytest.mark.parametrize("change, message", [
    (lambda a: {k: a[k] for k in ("a", "b", "out", "w")}, r"4 arguments given but the kernel takes 5 \(a, b, out, w, h\)"),
    (lambda a: {("width" if k == "w" else k): v for k, v in a.items()},
     r"parameter 3 \(w\): the pass names this argument 'width'"),
    (lambda a: {**a, "h": F32(2.0)}, r"parameter 4 \(h\): the kernel takes int, the pass gives float"),
    (lambda a: {**a, "b": I32(0)}, r"parameter 1 \(b\): int\(0\) given for a global .*pointer; it needs a buffer"),
    (lambda a: {**a, "w": Buf("x")}, r"parameter 3 \(w\): a buffer .* given for a private int parameter"),
])
def test_arguments_are_checked_against_the_kernel_signature(runtime, change, message):
    with pytest.raises(GraphError, match="pass Broken, kernel add_images[:,] " + message):
        _compile(runtime, lambda ctx: change(_good(ctx)))
    out = _compile(runtime, _good).execute({"x": np.ones((2, 4, 4), np.float32)})["out"]
    np.testing.assert_array_equal(out, 2.0)


def test_positional_arguments_are_checked_for_type(runtime):
    with pytest.raises(GraphError, match=r"parameter 4 \(h\): the kernel takes int, the pass gives uint"):
        _compile(runtime, lambda ctx: [Buf("x"), Buf("x"), Out("out"), np.int32(4), np.uint32(2)])
    out = _compile(runtime, lambda ctx: [Buf("x"), Buf("x"), Out("out"), np.int32(4), np.int32(2)]).execute(
        {"x": np.full((2, 4, 4), 0.25, np.float32)})["out"]
    np.testing.assert_array_equal(out, 0.5)


def test_a_numeric_setting_change_rebinds_without_builds_or_allocations(runtime):
    s = GraphicsSettings(ssao_enabled=True, bloom_enabled=True, ssr_enabled=True)
    proc = FrameProcessor(runtime, s)
    first = proc.demo(64, 36).image
    builds, allocations = runtime.build_count + runtime.cache_hits, proc._pool.allocations
    compiled = proc.compiled(64, 36, None, proc_camera(64, 36))
    s.ssao_radius = 1.5
    s.bloom_intensity = 0.6
    s.color_grading.exposure = 0.75
    s.ssao_sample_count = 24  # a run-time argument and a new constant table, not a define: no build
    second = proc.demo(64, 36).image
    assert proc.compiled(64, 36, None, proc_camera(64, 36)) is compiled  # the same compiled graph, re-bound
    assert (runtime.build_count + runtime.cache_hits, proc.rebinds, proc.loads) == (builds, 1, 1)
    assert proc._pool.allocations - allocations <= 1  # at most the new constant table
    assert np.abs(second - first).max() > 0.05
    fresh = FrameProcessor(runtime, GraphicsSettings.from_dict(s.to_dict())).demo(64, 36).image
    np.testing.assert_array_equal(second, fresh)  # re-bound == compiled from scratch
    s.ssgi_enabled = True  # structural: a new plan is bound (new programs for the new pass only)
    proc.demo(64, 36)
    assert proc.loads == 2 and runtime.build_count + runtime.cache_hits > builds  # built or loaded from disk


def proc_camera(w, h):
    from clfx.passes.demo_scene import demo_camera

    return demo_camera(w, h)


def test_programs_are_cached_by_source_hash(runtime):
    from clfx.passes.effects import CustomEffect, CustomEffectPass

    src = "// param: k float 0.5\nfloat4 halve(const clfx_fx* fx, float4 c, float k) { return c * k; }\n"

    def run(k: float):
        g = RenderGraph()
        g.add_input("scene_color")
        g.add_pass(CustomEffectPass(CustomEffect(source=src, name="halve", params={"k": k}), GraphicsSettings(),
                                    image="scene_color", display=False))
        g.add_output("scene_color")
        return g.compile(runtime, 3, 2).execute({"scene_color": np.ones((2, 3, 4), np.float32)})["scene_color"]

    run(0.5)
    before = runtime.build_count
    np.testing.assert_allclose(run(0.25)[..., :3], 0.25)  # another graph, another value: no build
    assert runtime.build_count == before


def test_transfers_stay_in_flight_until_the_frame_completes(runtime, monkeypatch):
    from clfx.device.executor import CompiledGraph

    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "x", "out"))
    g.add_output("out")
    compiled = g.compile(runtime, 8, 4)
    seen = []
    real_wait = CompiledGraph._wait

    def wait(self):
        seen.append(len(self._transfers))
        real_wait(self)

    monkeypatch.setattr(CompiledGraph, "_wait", wait)
    out = compiled.execute({"x": np.ones((4, 8, 4), np.float32)}, capture=["x"])
    assert seen == [3]  # one upload, one capture, one download: all held until the single wait
    assert compiled._transfers == [] and compiled._hold == []
    np.testing.assert_array_equal(out["out"], 2.0)
    np.testing.assert_array_equal(out["x"], 1.0)


def test_device_failures_are_device_errors(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "x", "out"))
    g.add_output("out")
    plan = g.plan(64, 64)
    plan.sizes[0] = runtime.info.max_alloc_bytes + 1  # a buffer the device cannot allocate
    with pytest.raises(DeviceError, match="allows at most"):
        runtime.load(plan)


def test_warm_up_launches_at_bind_change_no_result(runtime, monkeypatch):
    """Each newly bound kernel runs once on one work-group at bind time (over zeroed buffers), so drivers that
    compile at a first launch do it there; the frames are bit-identical with CLFX_WARM_UP=0, and a re-bind
    that keeps every kernel launches nothing again."""
    s = GraphicsSettings(ssao_enabled=True, bloom_enabled=True)
    s.depth_of_field.enabled = True
    results = {}
    for flag in ("1", "0"):
        monkeypatch.setenv("CLFX_WARM_UP", flag)
        fp = FrameProcessor(runtime, s, dither_bits=8)
        results[flag] = fp.demo(37, 23).image
        compiled = fp._compiled
        assert compiled._zeroed == (flag == "1" and not runtime.info.is_oclgrind)
    np.testing.assert_array_equal(results["1"], results["0"])
    monkeypatch.setenv("CLFX_WARM_UP", "1")
    calls = []
    compiled._warm_up = lambda fresh: calls.append(len(fresh))
    compiled.rebind(compiled.plan)
    assert calls == [0]
