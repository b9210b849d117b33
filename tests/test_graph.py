"""Render graph on a device: execution order, versioned writes and aliasing hold values, capture, timings,
the README's custom passes. The device-free planning tests are in test_plan.py."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.errors import GraphError
from clfx.graph import RenderGraph
from clfx.passes import BlitPass, ComputeGrayscalePass
from clfx.settings import GraphicsSettings
from tests.helpers import AddPass, chain_graph, random_dag

def _img(w, h, v):
    return np.full((h, w, 4), v, dtype=np.float32)


def test_custom_pass_orders_out_of_insertion_order(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("t1", "x", "out"))  # reads t1, written by a later pass
    g.add_pass(AddPass("x", "x", "t1"))
    g.add_output("out")
    plan = g.compile(runtime, 5, 3)
    assert [p.name for p in plan.plan.passes] == ["Add:t1", "Add:out"]
    out = plan.execute({"x": _img(5, 3, 1.5)})["out"]
    np.testing.assert_array_equal(out, 4.5)


def test_versioned_write_gets_its_own_buffer(runtime):
    g = RenderGraph()
    g.add_input("scene_color")
    g.add_pass(AddPass("scene_color", "scene_color", "scene_color", name="Double"))  # read-modify-write
    g.add_pass(AddPass("scene_color", "scene_color", "out", name="DoubleAgain"))
    g.add_output("out")
    plan = g.compile(runtime, 3, 2, keep=["scene_color@1"])
    v0, v1 = plan.plan.versions["scene_color@0"], plan.plan.versions["scene_color@1"]
    assert v0.physical != v1.physical
    out = plan.execute({"scene_color": _img(3, 2, 1.0)})
    np.testing.assert_array_equal(out["out"], 4.0)
    np.testing.assert_array_equal(plan.read("scene_color@1"), 2.0)
    np.testing.assert_array_equal(plan.read("scene_color@0"), 1.0)  # the input was not overwritten


def test_capture_survives_aliasing(runtime):
    plan = chain_graph(6).compile(runtime, 8, 4)  # two ping-pong buffers for six transients (test_plan.py)
    out = plan.execute({"x": _img(8, 4, 1.0)}, capture=["t1", "t3"])
    np.testing.assert_array_equal(out["t1"], 3.0)
    np.testing.assert_array_equal(out["t3"], 5.0)
    np.testing.assert_array_equal(out["t5"], 7.0)
    with pytest.raises(GraphError, match="aliased transient"):
        plan.read("t1")


@pytest.mark.parametrize("seed", range(25))
def test_random_dags_evaluate_like_numpy(runtime, seed):
    g, outs = random_dag(seed)
    plan = g.compile(runtime, 4, 4)
    # the results equal a NumPy evaluation of the same DAG
    x = np.random.default_rng(seed + 100).uniform(0, 1, (4, 4, 4)).astype(np.float32)
    values = {"in0": x.astype(np.float64)}
    for p in plan.plan.passes:
        values[p.out] = values[p.a] + values[p.b]
    res = plan.execute({"in0": x})
    for o in outs:
        np.testing.assert_allclose(res[str(o)], values[str(o)], rtol=1e-6)


def test_plan_text_names_the_device_and_timings(runtime):
    g = RenderGraph()
    g.add_input("input")
    g.add_pass(ComputeGrayscalePass("input", "grey"))
    g.add_pass(BlitPass("grey", "output", scale=0.5))
    g.add_output("output")
    plan = g.compile(runtime, 16, 8)
    text = plan.plan_text()
    assert "1. ComputeGrayscalePass" in text and "2. BlitPass" in text and runtime.info.short() in text
    plan.execute({"input": _img(16, 8, 0.5)})
    times = plan.pass_times_ms()
    assert set(times) == {"ComputeGrayscalePass", "BlitPass"} and all(t >= 0 for t in times.values())


def test_inputs_must_match_compiled_size(runtime):
    from clfx.errors import InputError

    g = RenderGraph()
    g.add_input("input")
    g.add_pass(BlitPass())
    g.add_output("output")
    plan = g.compile(runtime, 6, 4)
    with pytest.raises(InputError, match="is 5x4 but the graph was compiled for 6x4"):
        plan.execute({"input": _img(5, 4, 1.0)})
    with pytest.raises(InputError, match="missing graph inputs: input"):
        plan.execute({})


def _example(name: str, runtime, monkeypatch):
    """Import examples/NAME.py with Runtime.create returning the test's runtime."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_example", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod.Runtime, "create", staticmethod(lambda *a: runtime))
    return mod


def test_readme_custom_pass_example_runs(runtime, monkeypatch):
    mod = _example("custom_pass", runtime, monkeypatch)
    inv = mod.main()
    g = mod.configure_render_graph(RenderGraph(), GraphicsSettings(), source="demo")
    plain = g.compile(runtime, 320, 180).execute()["output"]
    np.testing.assert_allclose(inv[..., :3], 1.0 - plain[..., :3], atol=1e-7)


def test_readme_hdr_pass_example_runs_before_postprocess(runtime, monkeypatch):
    from clfx.settings import GraphicsSettings as GS

    mod = _example("custom_hdr_pass", runtime, monkeypatch)
    tinted = mod.main(tint=(0.5, 0.5, 0.5))
    # a 0.5 tint in HDR equals one stop less exposure in PostProcess
    s = GS()
    s.color_grading.exposure = -1.0
    g = mod.configure_render_graph(RenderGraph(), s, source="demo")
    want = g.compile(runtime, 320, 180).execute()["output"]
    np.testing.assert_allclose(tinted, want, atol=1.5 / 255)  # the dither differs by at most one step


def test_hdr_pass_example_retints_by_rebinding(runtime, monkeypatch):
    mod = _example("custom_hdr_pass", runtime, monkeypatch)
    mod.main(tint=(0.5, 0.5, 0.5))  # builds the programs once
    builds = runtime.build_count
    first, second = mod.main(tint=(1.0, 0.9, 0.8), retint=(0.5, 0.5, 0.5))
    assert runtime.build_count == builds  # neither the new graph nor the re-bind built anything
    np.testing.assert_array_equal(second, mod.main(tint=(0.5, 0.5, 0.5)))
    assert np.abs(first - second).max() > 0.05
