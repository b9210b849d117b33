"""Planning without a device: ordering, culling, validation errors, versions, aliasing, plan text and DOT,
symbolic arguments, and the chain's inputs derived from its Read declarations.

No test here takes the ``runtime`` fixture: tests/test_layers.py runs this file with pyopencl unimportable.
"""
from __future__ import annotations

import numpy as np
import pytest

from clfx.errors import GraphError, InputError
from clfx.graph import F4, FRAME, I32, U32, Buf, Cam, Const, Out, Pass, Read, RenderGraph, Resource, Step
from clfx.passes import BlitPass, ComputeGrayscalePass, PostProcessPass, configure_render_graph, required_inputs
from clfx.plan import Slot, missing_inputs
from clfx.settings import GraphicsSettings
from tests.helpers import AddPass, chain_graph, random_dag


def test_disabled_and_unneeded_passes_are_culled():
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "x", "unused"))
    g.add_pass(AddPass("x", "x", "off", name="Disabled", enabled=False))
    g.add_pass(AddPass("x", "x", "out"))
    g.add_output("out")
    plan = g.plan(4, 4)
    assert [p.name for p in plan.passes] == ["Add:out"]
    assert ("Disabled", "disabled") in plan.culled and ("Add:unused", "no output needs it") in plan.culled
    assert "culled: Disabled (disabled)" in plan.plan_text()


def test_passes_run_in_dependency_order_not_insertion_order():
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("t1", "x", "out"))  # reads t1, written by a later pass
    g.add_pass(AddPass("x", "x", "t1"))
    g.add_output("out")
    assert [p.name for p in g.plan(5, 3).passes] == ["Add:t1", "Add:out"]


def test_missing_producer_names_pass_and_resource():
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("x", "nowhere", "out"))
    g.add_output("out")
    with pytest.raises(GraphError, match=r"pass Add:out reads 'nowhere', but no enabled pass writes it"):
        g.plan(4, 4)
    assert list(missing_inputs(g)) == ["nowhere"]


def test_cycle_is_an_error():
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(AddPass("b", "x", "a"))
    g.add_pass(AddPass("a", "x", "b"))
    g.add_pass(AddPass("a", "b", "out"))
    g.add_output("out")
    with pytest.raises(GraphError, match=r"cycle among passes: Add:a, Add:b"):
        g.plan(4, 4)


def test_size_and_channel_mismatch_are_errors():
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(BlitPass("x", "small", scale=0.5))
    g.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g.add_output("output")
    # PostProcess reads scene_color, which nobody writes
    with pytest.raises(GraphError, match="pass PP reads 'scene_color'"):
        g.plan(8, 8)
    g2 = RenderGraph()
    g2.add_input("x")
    g2.add_pass(BlitPass("x", "scene_color", scale=0.5))
    g2.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g2.add_output("output")
    with pytest.raises(GraphError, match=r"pass PP reads 'scene_color' at 4x4 but needs 8x8"):
        g2.plan(8, 8)
    g3 = RenderGraph()
    g3.add_input("scene_color")
    g3.add_input("x")
    g3.add_pass(BlitPass("x", "ssao", channels=4))
    g3.add_pass(PostProcessPass(GraphicsSettings(), name="PP"))
    g3.add_output("output")
    with pytest.raises(GraphError, match=r"pass PP reads 'ssao' with 4 channel\(s\) but accepts 1"):
        g3.plan(8, 8)


def test_guides_are_read_declarations():
    """A half-float or half-size depth is refused by the plan, naming the pass (no hand-written check)."""
    from clfx.camera import Camera
    from clfx.buffers import ImageDesc
    from clfx.passes import SsaoPass

    s = GraphicsSettings(ssao_enabled=True)
    for desc, why in ((ImageDesc(8, 8, 1, "float16"), "stored as float16 but needs float32"),
                      (ImageDesc(4, 4, 1, "float32"), "at 4x4 but needs 8x8")):
        g = RenderGraph()
        g.add_input("depth", channels=1)
        g.add_input("normals")
        g.add_pass(SsaoPass(s, Camera.from_fov(8, 8, 50)))
        g.add_output("ssao_raw")
        with pytest.raises(GraphError, match=f"pass SsaoPass reads 'depth' {why}"):
            g.plan(8, 8, inputs={"depth": desc})


def test_versioned_write_gets_its_own_buffer():
    g = RenderGraph()
    g.add_input("scene_color")
    g.add_pass(AddPass("scene_color", "scene_color", "scene_color", name="Double"))  # read-modify-write
    g.add_pass(AddPass("scene_color", "scene_color", "out", name="DoubleAgain"))
    g.add_output("out")
    plan = g.plan(3, 2, keep=["scene_color@1"])
    v0, v1 = plan.versions["scene_color@0"], plan.versions["scene_color@1"]
    assert v0.physical != v1.physical and v1.kind == "kept"


def test_aliasing_reuses_buffers():
    g = chain_graph(6)
    plan = g.plan(8, 4)
    assert plan.transient_bytes < plan.transient_bytes_unaliased
    assert plan.transient_bytes == 2 * 8 * 4 * 16  # a chain needs two ping-pong buffers


@pytest.mark.parametrize("seed", range(25))
def test_random_dags_never_share_a_buffer_between_overlapping_lifetimes(seed):
    g, _ = random_dag(seed)
    plan = g.plan(4, 4)
    trans = [v for v in plan.versions.values() if v.kind == "transient"]
    for i, a in enumerate(trans):
        for b in trans[i + 1:]:
            (a0, a1), (b0, b1) = a.lifetime, b.lifetime
            if not (a1 < b0 or b1 < a0):
                assert a.physical != b.physical, f"{a.key} {a.lifetime} and {b.key} {b.lifetime} share a buffer"
    dedicated = [v.physical for v in plan.versions.values() if v.kind != "transient"]
    assert len(set(dedicated)) == len(dedicated)
    assert not set(dedicated) & {v.physical for v in trans}
    # every buffer argument of every step points at the slot of the version it names
    for step in plan.steps:
        for _, a in step.args:
            if isinstance(a, Slot) and a.index is not None:
                assert plan.versions[a.what].physical == a.index


def test_plan_text_and_dot():
    g = RenderGraph()
    g.add_input("input")
    g.add_pass(ComputeGrayscalePass("input", "grey"))
    g.add_pass(BlitPass("grey", "output", scale=0.5))
    g.add_output("output")
    plan = g.plan(16, 8)
    text = plan.plan_text()
    assert "1. ComputeGrayscalePass" in text and "2. BlitPass" in text and "transient memory" in text
    assert "(1 kernel)" in text and plan.kernel_count() == 2
    dot = plan.to_dot()
    assert dot.startswith("digraph clfx {") and dot.rstrip().endswith("}")
    assert '"input@0" -> "pass:ComputeGrayscalePass"' in dot
    assert '"pass:ComputeGrayscalePass" -> "grey@1"' in dot and '"pass:BlitPass" -> "output@1"' in dot


def test_graph_api_errors():
    g = RenderGraph()
    g.add_pass(BlitPass("a", "b"))
    with pytest.raises(GraphError, match="already in the graph"):
        g.add_pass(BlitPass("a", "c"))
    with pytest.raises(GraphError, match="no pass named 'Nope'"):
        g.add_pass(BlitPass("a", "c", name="B2"), before="Nope")
    g.add_pass(BlitPass("a", "c", name="B0"), before="BlitPass")
    assert [p.name for p in g.passes] == ["B0", "BlitPass"]
    with pytest.raises(GraphError, match="no outputs"):
        g.plan(4, 4)


class _ArgsPass(Pass):
    """A pass whose one step takes whatever arguments the test gives."""

    reads = (Read("x"),)
    writes = (Resource("y"),)

    def __init__(self, args) -> None:
        super().__init__("ArgsPass")
        self.args = args

    def steps(self, ctx):
        return [Step("k", ctx.grid(), self.args, source="__kernel void k() {}")]


def _plan_args(args):
    g = RenderGraph()
    g.add_input("x")
    g.add_pass(_ArgsPass(args))
    g.add_output("y")
    return g.plan(4, 2).steps[0].args


def test_symbolic_arguments_resolve_to_slots_tables_and_typed_scalars():
    table = np.arange(8, dtype=np.float32)
    args = _plan_args({"src": Buf("x"), "dst": Out("y"), "t": Const(table), "n": I32(3), "s": U32(-1),
                       "c": F4(1, 2, 3, 4), "f": FRAME, "legacy": np.float32(0.5)})
    kinds = {name: a for name, a in args}
    assert kinds["src"].what == "x@0" and kinds["dst"].what == "y@1"
    assert kinds["src"].index != kinds["dst"].index
    np.testing.assert_array_equal(kinds["t"].data, table)
    assert kinds["n"].ctype == "int" and int(kinds["n"].value[0]) == 3
    assert kinds["s"].ctype == "uint" and int(kinds["s"].value[0]) == 0xFFFFFFFF
    assert kinds["c"].ctype == "float4" and kinds["c"].value.tolist() == [1, 2, 3, 4]
    assert kinds["f"] is FRAME and kinds["legacy"].ctype == "float"
    table[:] = 0  # a Const holds a copy
    assert kinds["t"].data[1] == 1


@pytest.mark.parametrize("bad, message", [
    ({"a": 3}, r"int 3 is not a kernel argument; use Buf/Out"),
    ({"a": np.float64(1.0)}, "numpy float64 is not a kernel type"),
    ({"a": Buf("nope")}, r"Buf\('nope'\) is neither read nor written"),
    ({"a": Out("x")}, r"Out\('x'\) is not written by the pass"),
    ({"a": Cam(None, "ArgsPass")}, "ArgsPass needs the camera"),
])
def test_bad_symbolic_arguments_name_pass_kernel_and_parameter(bad, message):
    with pytest.raises(GraphError, match=f"pass ArgsPass, kernel k, parameter a: .*{message}"):
        _plan_args(bad)


def test_chain_inputs_come_from_read_declarations():
    def needs(**kw) -> tuple[str, ...]:
        s = GraphicsSettings(**{k: v for k, v in kw.items() if "." not in k})
        for k, v in kw.items():
            if "." in k:
                s.set_path(k, v)
        return required_inputs(s)

    assert needs() == ("scene_color",)
    assert needs(ssao_enabled=True) == ("scene_color", "depth", "normals")
    assert needs(ssr_enabled=True, reconstruct_normals=True) == ("scene_color", "depth")
    assert needs(**{"depth_of_field.enabled": True}) == ("scene_color", "depth")
    assert needs(**{"depth_of_field.enabled": True, "depth_of_field.tilt_shift_enabled": True}) == ("scene_color",)
    assert needs(outline_enabled=True) == ("scene_color", "selection_mask")
    assert needs(outline_enabled=True, outline_select=(3,)) == ("scene_color", "object_id")


def test_missing_chain_inputs_say_how_to_supply_them():
    s = GraphicsSettings(outline_enabled=True)
    with pytest.raises(InputError, match=r"the outline needs a selection mask channel; give one \(--mask NAME or "
                                         r"mask=file.exr\), or --no-outline"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color",))


def test_missing_camera_names_the_quality_preset_and_the_ways_out():
    """--quality high switches SSAO on (the original design's preset): a frame without a camera then fails,
    and the message says why and how out (a camera, or --no-ssao)."""
    from clfx.settings import set_quality_high

    s = set_quality_high(GraphicsSettings())
    with pytest.raises(InputError, match=r"SSAO needs the camera .*--quality medium and high switch SSAO on.*"
                                         r"--fov DEGREES.*; or --no-ssao"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color", "depth", "normals"))
