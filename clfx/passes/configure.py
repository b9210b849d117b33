"""``configure_render_graph``: the default chain of passes built from ``GraphicsSettings``."""
from __future__ import annotations

from clfx.camera import Camera
from clfx.errors import InputError
from clfx.graph import RenderGraph
from clfx.passes.bloom import BloomPass
from clfx.passes.demo import DemoScenePass, demo_camera
from clfx.passes.dof import DepthOfFieldPass
from clfx.passes.effects import CustomEffect, CustomEffectPass, EffectsPass
from clfx.passes.outline import OutlinePass
from clfx.passes.postprocess import DitherPass, PostProcessPass
from clfx.passes.screen_space import (NormalsFromDepthPass, SsaoBlurPass, SsaoPass, SsgiBlurPass, SsgiPass,
                                      SsrBlurPass, SsrPass)
from clfx.settings import EffectsPlacement, GraphicsSettings

#: graph inputs a frame can provide, with their channel counts
INPUT_CHANNELS = {"scene_color": 4, "depth": 1, "normals": 4, "selection_mask": 1, "object_id": 1,
                  "reflectivity": 1, "albedo": 4}

def configure_render_graph(graph: RenderGraph, settings: GraphicsSettings, *, source: str = "inputs",
                           inputs: tuple[str, ...] = ("scene_color", "depth", "normals"),
                           camera: Camera | None = None, output: str = "output", output_dtype: str = "float32",
                           dither_bits: int = 8, floor_reflectivity: float = 0.5, linear_output: bool = False) -> RenderGraph:
    """Build the default chain into ``graph``: G-buffer source, screen-space lighting, DoF, bloom, PostProcess.

    ``source="inputs"`` declares ``inputs`` as graph inputs (uploaded from files or arrays);
    ``source="demo"`` renders the built-in scene on the device instead. Disabled passes are culled and the
    passes that read their outputs fall back to neutral values.

    SSAO, SSGI and SSR need ``depth``, ``normals`` (or ``settings.reconstruct_normals``, which adds a
    NormalsFromDepthPass when the inputs have no normals) and ``camera``; a missing one is an InputError
    that says how to supply it. ``floor_reflectivity`` is the demo floor's (SSR mixes by it).
    """
    settings.validate()
    screen_space = settings.ssao_enabled or settings.ssgi_enabled or settings.ssr_enabled
    if source == "demo":
        graph.add_pass(DemoScenePass(camera, floor_reflectivity=floor_reflectivity))
    elif source == "inputs":
        for name in inputs:
            graph.add_input(name, channels=INPUT_CHANNELS.get(name, 4))
        if screen_space:
            _check_screen_space_inputs(settings, inputs, camera)
            if "normals" not in inputs:
                graph.add_pass(NormalsFromDepthPass(settings, camera))
    else:
        raise ValueError(f"source must be 'inputs' or 'demo', got {source!r}")
    cam = camera if camera is not None or source != "demo" else demo_camera  # demo: built for the frame size
    for p in (SsaoPass, SsaoBlurPass, SsgiPass, SsgiBlurPass, SsrPass, SsrBlurPass):
        graph.add_pass(p(settings, cam))
    dof = settings.depth_of_field
    if source == "inputs" and dof.enabled and not dof.tilt_shift_enabled and "depth" not in inputs:
        raise InputError("depth of field needs a depth channel (linear view depth); give one (e.g. depth=z.exr or "
                         "--depth NAME), use --tilt-shift (screen-space, no depth), or disable --dof")
    # DoF blurs the lit scene colour; bloom reads the DoF result (passes.md section 2)
    graph.add_pass(DepthOfFieldPass(settings, camera))
    graph.add_pass(BloomPass(settings))
    hdr = settings.effects.placement is EffectsPlacement.Hdr
    customs = [CustomEffect.from_spec(spec) for spec in settings.effects.custom]
    if hdr:
        _add_effects(graph, settings, customs, "scene_color", "float32", display=False)
    # effects or an outline on the display image: dither after them, as the very last pass
    late_dither = dither_bits == 8 and not linear_output and (
        settings.outline_enabled or (not hdr and (settings.effects.any_builtin or bool(customs))))
    graph.add_pass(PostProcessPass(settings, output=output, dtype=output_dtype,
                                   dither_bits=0 if late_dither else dither_bits, linear=linear_output))
    if not hdr:
        _add_effects(graph, settings, customs, output, output_dtype, display=True)
    if source == "inputs" and settings.outline_enabled:
        need = "object_id" if settings.outline_select else "selection_mask"
        if need not in inputs:
            raise InputError(f"the outline needs a {'object-id' if settings.outline_select else 'selection mask'} "
                             f"channel; give one ({'--ids NAME' if settings.outline_select else '--mask NAME'} or "
                             f"{'ids' if settings.outline_select else 'mask'}=file.exr) or disable --outline")
    graph.add_pass(OutlinePass(settings, image=output, dtype=output_dtype))
    if late_dither:
        graph.add_pass(DitherPass(settings, image=output, dtype=output_dtype))
    graph.add_output(output)
    return graph


def _add_effects(graph: RenderGraph, settings: GraphicsSettings, customs: list, image: str, dtype: str,
                 display: bool) -> None:
    """EffectsPass (culled when every built-in is off), then each custom effect in order."""
    graph.add_pass(EffectsPass(settings, image=image, dtype=dtype, display=display))
    for k, fx in enumerate(customs):
        graph.add_pass(CustomEffectPass(fx, settings, image=image, dtype=dtype, name=f"CustomEffect{k}:{fx.name}",
                                        display=display))


def _check_screen_space_inputs(settings: GraphicsSettings, inputs: tuple[str, ...], camera: Camera | None) -> None:
    enabled = [n for n, on in (("SSAO", settings.ssao_enabled), ("SSGI", settings.ssgi_enabled),
                               ("SSR", settings.ssr_enabled)) if on]
    who = "/".join(enabled)
    if "depth" not in inputs:
        raise InputError(f"{who} needs a depth channel (linear view depth); give one (e.g. depth=z.exr or "
                         f"--depth NAME) or disable {who}")
    if "normals" not in inputs and not settings.reconstruct_normals:
        raise InputError(f"{who} needs view- or world-space normals; give a normals channel (e.g. --normals NAME), "
                         f"or --reconstruct-normals to derive them from depth")
    if camera is None:
        raise InputError(f"{who} needs the camera to place pixels in view space: give --camera cam.json, "
                         f"--fov DEGREES, or --focal-length MM with --sensor MM")
