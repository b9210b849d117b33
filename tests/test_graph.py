"""Render graph: ordering, culling, validation errors, versioned writes, aliasing, DOT, capture, custom passes."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.errors import GraphError
from clfx.graph import Pass, Read, RenderGraph, Resource, Step
from clfx.passes import BlitPass, ComputeGrayscalePass, PostProcessPass
from clfx.settings import GraphicsSettings

# A user-defined pass with its kernel as source text: out = a + b (the README's custom-pass example).
ADD_SOURCE = """
#include "clfx_image.h"
__kernel void add_images(__global const uchar* a, __global const uchar* b, __global uchar* out, int w, int h)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    clfx_store(out, i, clfx_load(a, i, 4, 0) + clfx_load(b, i, 4, 0), 4, 0);
}
"""


class AddPass(Pass):
    def __init__(self, a: str, b: str, out: str, name: str | None = None, enabled: bool = True) -> None:
        super().__init__(name or f"Add:{out}")
        self.a, self.b, self.out = a, b, out
        self.reads = (Read(a), Read(b))
        self.writes = (Resource(out, 4, "float32"),)
        self._enabled = enabled

    @property
    def enabled(self) -> bool:
        return self._enabled

    def steps(self, ctx):
        args = [ctx.buffer(self.a), ctx.buffer(self.b), ctx.output(self.out), np.int32(ctx.width), np.int32(ctx.height)]
        return [Step("add_images", ctx.grid(), args, source=ADD_SOURCE, source_name="add_images.cl")]


def _img(w, h, v):
    return np.full((h, w, 4), v, dtype=np.float32)


def test_custom_pass_orders_out_of_insertion_order(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("t1", "x", "out"))  # reads t1, written by a later pass
    g.add_pass(AddPass("x", "x", "t1"))
    g.add_output("out")
    plan = g.compile(runtime, 5, 3)
    assert [p.name for p in plan.passes] == ["Add:t1", "Add:out"]
    out = plan.execute({"x": _img(5, 3, 1.5)})["out"]
    np.testing.assert_array_equal(out, 4.5)


def test_disabled_and_unneeded_passes_are_culled(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "x", "unused"))
    g.add_pass(AddPass("x", "x", "off", name="Disabled", enabled=False))
    g.add_pass(AddPass("x", "x", "out"))
    g.add_output("out")
    plan = g.compile(runtime, 4, 4)
    assert [p.name for p in plan.passes] == ["Add:out"]
    assert ("Disabled", "disabled") in plan.culled and ("Add:unused", "no output needs it") in plan.culled
    assert "culled: Disabled (disabled)" in plan.plan_text()


def test_missing_producer_names_pass_and_resource(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "nowhere", "out"))
    g.add_output("out")
    with pytest.raises(GraphError, match=r"pass Add:out reads 'nowhere', but no enabled pass writes it"):
        g.compile(runtime, 4, 4)


def test_cycle_is_an_error(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("b", "x", "a"))
    g.add_pass(AddPass("a", "x", "b"))
    g.add_pass(AddPass("a", "b", "out"))
    g.add_output("out")
    with pytest.raises(GraphError, match=r"cycle among passes: Add:a, Add:b"):
        g.compile(runtime, 4, 4)


def test_size_and_channel_mismatch_are_errors(runtime):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(BlitPass("x", "small", scale=0.5))
    g.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g.add_output("output")
    # PostProcess reads scene_color, which nobody writes
    with pytest.raises(GraphError, match="pass PP reads 'scene_color'"):
        g.compile(runtime, 8, 8)
    g2 = RenderGraph()
    g2.add_input("x")
    g2.add_pass(BlitPass("x", "scene_color", scale=0.5))
    g2.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g2.add_output("output")
    with pytest.raises(GraphError, match=r"pass PP reads 'scene_color' at 4x4 but needs 8x8"):
        g2.compile(runtime, 8, 8)
    g3 = RenderGraph()
    g3.add_input("scene_color")
    g3.add_input("x")
    g3.add_pass(BlitPass("x", "ssao", channels=4))
    g3.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g3.add_output("output")
    with pytest.raises(GraphError, match=r"pass PP reads 'ssao' with 4 channel\(s\) but accepts 1"):
        g3.compile(runtime, 8, 8)


def test_versioned_write_gets_its_own_buffer(runtime):
    g = RenderGraph()
    g.add_input("scene_color")
    g.add_pass(AddPass("scene_color", "scene_color", "scene_color", name="Double"))  # read-modify-write
    g.add_pass(AddPass("scene_color", "scene_color", "out", name="DoubleAgain"))
    g.add_output("out")
    plan = g.compile(runtime, 3, 2, keep=["scene_color@1"])
    v0, v1 = plan.versions["scene_color@0"], plan.versions["scene_color@1"]
    assert v0.physical != v1.physical
    out = plan.execute({"scene_color": _img(3, 2, 1.0)})
    np.testing.assert_array_equal(out["out"], 4.0)
    np.testing.assert_array_equal(plan.read("scene_color@1"), 2.0)
    np.testing.assert_array_equal(plan.read("scene_color@0"), 1.0)  # the input was not overwritten


def test_aliasing_reuses_buffers_and_capture_survives_it(runtime):
    g = RenderGraph()
    g.add_input("x")
    prev = "x"
    for k in range(6):  # a chain: each transient dies after the next pass
        g.add_pass(AddPass(prev, "x", f"t{k}"))
        prev = f"t{k}"
    g.add_output(prev)
    plan = g.compile(runtime, 8, 4)
    assert plan.transient_bytes < plan.transient_bytes_unaliased
    assert plan.transient_bytes == 2 * 8 * 4 * 16  # a chain needs two ping-pong buffers
    out = plan.execute({"x": _img(8, 4, 1.0)}, capture=["t1", "t3"])
    np.testing.assert_array_equal(out["t1"], 3.0)
    np.testing.assert_array_equal(out["t3"], 5.0)
    np.testing.assert_array_equal(out["t5"], 7.0)
    with pytest.raises(GraphError, match="aliased transient"):
        plan.read("t1")


@pytest.mark.parametrize("seed", range(25))
def test_random_dags_never_share_a_buffer_between_overlapping_lifetimes(runtime, seed):
    rng = np.random.default_rng(seed)
    g = RenderGraph()
    g.add_input("in0")
    names = ["in0"]
    for k in range(int(rng.integers(3, 14))):
        a, b = rng.choice(names, 2)
        out = f"r{k}" if rng.random() < 0.8 or k == 0 else str(rng.choice(names[1:] or ["r0"]))
        p = AddPass(str(a), str(b), out, name=f"P{k}")
        g.add_pass(p)
        if out not in names:
            names.append(out)
    outs = set(rng.choice(names[1:], size=min(2, len(names) - 1), replace=False))
    for o in outs:
        g.add_output(str(o))
    plan = g.compile(runtime, 4, 4)
    trans = [v for v in plan.versions.values() if v.kind == "transient"]
    for i, a in enumerate(trans):
        for b in trans[i + 1:]:
            (a0, a1), (b0, b1) = a.lifetime, b.lifetime
            if not (a1 < b0 or b1 < a0):
                assert a.physical != b.physical, f"{a.key} {a.lifetime} and {b.key} {b.lifetime} share a buffer"
    dedicated = [v.physical for v in plan.versions.values() if v.kind != "transient"]
    assert len(set(dedicated)) == len(dedicated)
    assert not set(dedicated) & {v.physical for v in trans}
    # and the results equal a NumPy evaluation of the same DAG
    x = np.random.default_rng(seed + 100).uniform(0, 1, (4, 4, 4)).astype(np.float32)
    values = {"in0": x.astype(np.float64)}
    for p in plan.passes:
        values[p.out] = values[p.a] + values[p.b]
    res = plan.execute({"in0": x})
    for o in outs:
        np.testing.assert_allclose(res[str(o)], values[str(o)], rtol=1e-6)


def test_plan_text_dot_and_timings(runtime):
    g = RenderGraph()
    g.add_input("input")
    g.add_pass(ComputeGrayscalePass("input", "grey"))
    g.add_pass(BlitPass("grey", "output", scale=0.5))
    g.add_output("output")
    plan = g.compile(runtime, 16, 8)
    text = plan.plan_text()
    assert "1. ComputeGrayscalePass" in text and "2. BlitPass" in text and "transient memory" in text
    dot = plan.to_dot()
    assert dot.startswith("digraph clfx {") and dot.rstrip().endswith("}")
    assert '"input@0" -> "pass:ComputeGrayscalePass"' in dot
    assert '"pass:ComputeGrayscalePass" -> "grey@1"' in dot and '"pass:BlitPass" -> "output@1"' in dot
    plan.execute({"input": _img(16, 8, 0.5)})
    times = plan.pass_times_ms()
    assert set(times) == {"ComputeGrayscalePass", "BlitPass"} and all(t >= 0 for t in times.values())


def test_graph_api_errors(runtime):
    g = RenderGraph()
    g.add_pass(BlitPass("a", "b"))
    with pytest.raises(GraphError, match="already in the graph"):
        g.add_pass(BlitPass("a", "c"))
    with pytest.raises(GraphError, match="no pass named 'Nope'"):
        g.add_pass(BlitPass("a", "c", name="B2"), before="Nope")
    g.add_pass(BlitPass("a", "c", name="B0"), before="BlitPass")
    assert [p.name for p in g.passes] == ["B0", "BlitPass"]
    with pytest.raises(GraphError, match="no outputs"):
        g.compile(runtime, 4, 4)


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
