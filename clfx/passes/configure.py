"""``configure_render_graph``: the default chain of passes built from ``GraphicsSettings``."""
from __future__ import annotations

from clfx.camera import CAMERA_WAYS, Camera
from clfx.errors import InputError, UsageError
from clfx.gbuffer import BY_RESOURCE, RESOURCES, input_channels
from clfx.graph import RenderGraph
from clfx.passes.bilateral import SsaoBlurPass, SsgiBlurPass, SsrBlurPass
from clfx.passes.bloom import BloomPass
from clfx.passes.colorspace import ColorSpacePass
from clfx.passes.cryptomatte import CryptomattePass
from clfx.passes.demo_scene import DemoEnvironmentPass, DemoScenePass, demo_camera
from clfx.passes.dither import DitherPass
from clfx.passes.dof import DepthOfFieldPass
from clfx.passes.glare import GlarePass
from clfx.passes.lens import LensDistortionPass
from clfx.passes.motion_blur import MotionBlurPass
from clfx.custom_effects import CustomEffect
from clfx.passes.effects import CustomEffectPass, EffectsPass
from clfx.passes.normals import NormalsFromDepthPass
from clfx.passes.outline import OutlinePass
from clfx.passes.postprocess import ChainFiles, PostProcessPass, load_chain_files
from clfx.passes.ssao import SsaoPass
from clfx.passes.ssgi import SsgiPass
from clfx.passes.ssr import SsrPass
from clfx.passes.temporal import SsaoTemporalPass, SsgiTemporalPass
from clfx.plan import missing_inputs
from clfx.settings import EffectsPlacement, GraphicsSettings
from clfx.temporal import TemporalFrame

#: a stand-in camera for deriving the needed inputs (what a chain reads does not depend on the camera)
_ANY_CAMERA = Camera.from_fov(16, 16, 50.0)


def configure_render_graph(graph: RenderGraph, settings: GraphicsSettings, *, source: str = "inputs",
                           inputs: tuple[str, ...] = ("scene_color", "depth", "normals"),
                           camera: Camera | None = None, output: str = "output", output_dtype: str = "float32",
                           dither_bits: int = 8, floor_reflectivity: float = 0.5, linear_output: bool = False,
                           environment_size: tuple[int, int] | None = None,
                           cryptomatte: tuple[tuple[int, ...], int] | None = None,
                           temporal: TemporalFrame | None = None, files: ChainFiles | None = None,
                           margins: tuple[int, int, int, int] = (0, 0, 0, 0)) -> RenderGraph:
    """Build the default chain into ``graph``: G-buffer source, screen-space lighting, DoF, bloom, PostProcess.

    ``source="inputs"`` declares ``inputs`` as graph inputs (uploaded from files or arrays);
    ``source="demo"`` renders the built-in scene on the device instead. Disabled passes are culled and the
    passes that read their outputs fall back to neutral values.

    What the chain needs comes from its passes' declarations: a G-buffer input that an enabled pass reads
    (not optionally) and that ``inputs`` lacks is an InputError naming the passes and saying how to supply
    it, and so is a missing ``camera`` for the passes that place pixels in view space (SSAO, SSGI, SSR).
    With ``settings.reconstruct_normals`` a NormalsFromDepthPass supplies absent normals.
    ``floor_reflectivity`` is the demo floor's (SSR mixes by it). An ``environment`` input (a lat-long map of
    ``environment_size``) is what SSR reflects where its march finds nothing; the demo has its own sky.
    With ``settings.matte``, a CryptomattePass makes the selection mask from the ``cryptomatte`` input;
    ``cryptomatte`` = (the selected ids' bits, the number of rank planes) of the frame. ``temporal`` is the
    frame's place in a shot (:class:`clfx.temporal.TemporalFrame`): with ``settings.temporal`` on, SSAO and SSGI
    take the frame's own noise and are accumulated over the earlier frames it names. ``margins``: the frame is an
    overscan's data window reaching this far beyond its display window (left, top, right, bottom), on which lens
    distortion centres its model.
    """
    files = files if files is not None else load_chain_files(settings)
    return _build(graph, settings, source=source, inputs=inputs, camera=camera, output=output,
                  output_dtype=output_dtype, dither_bits=dither_bits, floor_reflectivity=floor_reflectivity,
                  linear_output=linear_output, check=True, environment_size=environment_size, cryptomatte=cryptomatte,
                  temporal=temporal, files=files, margins=margins)


def _build(graph: RenderGraph, settings: GraphicsSettings, *, source: str, inputs: tuple[str, ...],
           camera: Camera | None, check: bool, output: str = "output", output_dtype: str = "float32",
           dither_bits: int = 8, floor_reflectivity: float = 0.5, linear_output: bool = False,
           environment_size: tuple[int, int] | None = None, cryptomatte: tuple[tuple[int, ...], int] | None = None,
           temporal: TemporalFrame | None = None, files: ChainFiles | None = None,
           margins: tuple[int, int, int, int] = (0, 0, 0, 0)) -> RenderGraph:
    screen_space = settings.ssao_enabled or settings.ssgi_enabled or settings.ssr_enabled
    if source == "demo":
        graph.add_pass(DemoScenePass(camera, floor_reflectivity=floor_reflectivity))
        graph.add_pass(DemoEnvironmentPass())
        for name in ("scene_color", "albedo"):  # the demo is lit in Rec.709
            graph.add_pass(ColorSpacePass(settings, name, source="rec709"))
    elif source == "inputs":
        for name in inputs:
            if name == "environment":
                if environment_size is None:
                    raise UsageError("an environment input needs environment_size=(width, height)")
                graph.add_input(name, channels=4, size=tuple(environment_size))
            elif name == "cryptomatte":
                continue  # its size is the frame's times the ranks: declared with the pass below
            else:
                graph.add_input(name, channels=input_channels(name))
        for name in ("scene_color", "albedo"):  # into the working space (culled when already in it)
            if name in inputs:
                graph.add_pass(ColorSpacePass(settings, name))
        if screen_space and "normals" not in inputs and settings.reconstruct_normals:
            graph.add_pass(NormalsFromDepthPass(settings, camera))
        if settings.matte:
            _add_matte(graph, inputs, cryptomatte)
    else:
        raise UsageError(f"source must be 'inputs' or 'demo', got {source!r}")
    cam = camera if camera is not None or source != "demo" else demo_camera  # demo: built for the frame size
    for p in (SsaoPass, SsaoBlurPass, SsaoTemporalPass, SsgiPass, SsgiBlurPass, SsgiTemporalPass, SsrPass,
              SsrBlurPass):
        graph.add_pass(p(settings, cam, temporal=temporal))
    # DoF blurs the lit scene colour - with the screen-space lighting in it, so that the lens blurs reflections
    # and AO too (their edges stayed sharp over a blurred image); bloom reads the DoF result (docs/conventions.md,
    # section 4)
    dof = DepthOfFieldPass(settings, camera)
    blur = MotionBlurPass(settings)
    lens = LensDistortionPass(settings, stmap=files.stmap if files is not None else None, margins=margins)
    bends = (dof.enabled and not dof.visualizing) or blur.enabled or lens.enabled  # passes that move pixels
    split = bends and screen_space and not settings.ssao_visualization
    if split:
        graph.add_pass(PostProcessPass(settings, output="scene_color", stage="lighting", name="LightingCompositePass",
                                       files=files))
    graph.add_pass(dof)
    graph.add_pass(blur)  # after the lens's defocus; the vectors are in the undistorted frame's pixels
    graph.add_pass(lens)  # the lens bends the lit, defocused frame; bloom spreads what it shows
    graph.add_pass(GlarePass(settings))  # the lens's glare, on what it shows
    graph.add_pass(BloomPass(settings))
    hdr = settings.effects.placement is EffectsPlacement.Hdr
    customs = list(files.customs) if files is not None else [CustomEffect.from_spec(c) for c in settings.effects.custom]
    if hdr:
        _add_effects(graph, settings, customs, "scene_color", "float32", display=False)
    # effects or an outline on the display image: dither after them, as the very last pass
    late_dither = dither_bits == 8 and not linear_output and (
        settings.outline_enabled or (not hdr and (settings.effects.any_builtin or bool(customs))))
    graph.add_pass(PostProcessPass(settings, output=output, dtype=output_dtype,
                                   dither_bits=0 if late_dither else dither_bits, linear=linear_output,
                                   stage="display" if split else "all", files=files))
    if not hdr:
        _add_effects(graph, settings, customs, output, output_dtype, display=True)
    graph.add_pass(OutlinePass(settings, image=output, dtype=output_dtype))
    if late_dither:
        graph.add_pass(DitherPass(settings, image=output, dtype=output_dtype))
    graph.add_output(output)
    if source == "inputs" and check:
        check_inputs(graph, camera)
    return graph


def check_inputs(graph: RenderGraph, camera: Camera | None) -> None:
    """The configured chain's needs, from its declarations: the camera first, then each missing G-buffer
    input, as an InputError that names the passes (by label) and says how to supply it."""
    need_camera = [p for p in graph.passes if p.enabled and p.needs_camera]
    if need_camera and camera is None:
        who = "/".join(dict.fromkeys(p.label or p.name for p in need_camera))
        outs = list(dict.fromkeys(a for p in need_camera for a in p.if_missing))
        why = (" (--quality medium and high switch SSAO on)"
               if any(getattr(p, "switch", "") == "ssao_enabled" for p in need_camera) else "")
        raise InputError(f"{who} needs the camera to place pixels in view space{why}: {CAMERA_WAYS}"
                         + (f"; or {', or '.join(outs)}" if outs else ""))
    for name, readers in missing_inputs(graph).items():
        who = "/".join(dict.fromkeys(p.label or p.name for p in readers))
        alts = list(dict.fromkeys(a for p in readers for a in p.if_missing))
        role = BY_RESOURCE.get(name)
        what, give = (role.what, role.give) if role else (f"the graph input {name!r}", "add it as an input")
        alt = ""
        if alts:
            alt = ", " + ", ".join(alts[:-1]) + (", or " if len(alts) > 1 else "or ") + alts[-1]
        raise InputError(f"{who} needs {what}; give one ({give}){alt}")


#: what planning learnt of a configuration's chain, by the settings' cache key (a run asks several times, the tune
#: page on every change): its required inputs, the resources it writes, whether a pass needs a camera
_FACTS: dict[str, tuple[tuple[str, ...], tuple[str, ...], bool]] = {}
_FACTS_KEPT = 64


def chain_facts(settings: GraphicsSettings) -> tuple[tuple[str, ...], tuple[str, ...], bool]:
    """(required G-buffer inputs, resources written, camera needed) of the chain configured from ``settings``,
    derived from its passes' declarations once per distinct settings (pure planning, no device)."""
    key = settings.cache_key()
    facts = _FACTS.get(key)
    if facts is None:
        have: list[str] = ["scene_color"]
        while True:  # the inputs the passes cannot run without (a pass's optional reads are not required)
            graph = _build(RenderGraph(), settings, source="inputs", inputs=tuple(have), camera=_ANY_CAMERA,
                           check=False)
            missing = [n for n in missing_inputs(graph) if n in RESOURCES and n not in have]
            if not missing:
                break
            have += missing
        written: list[str] = []
        for p in graph.passes:
            if p.enabled:
                written += [r.name for r in p.writes if r.name not in written]
        # a camera: with every G-buffer input given, so that passes an optional input brings count too
        every = _build(RenderGraph(), settings, source="inputs", inputs=RESOURCES, camera=_ANY_CAMERA, check=False)
        facts = (tuple(n for n in RESOURCES if n in have), tuple(written),
                 any(p.enabled and p.needs_camera for p in every.passes))
        if len(_FACTS) >= _FACTS_KEPT:
            _FACTS.pop(next(iter(_FACTS)))
        _FACTS[key] = facts
    return facts


def required_inputs(settings: GraphicsSettings) -> tuple[str, ...]:
    """The G-buffer graph inputs the chain configured from ``settings`` cannot run without, derived from
    its passes' ``Read`` declarations (a pass's optional reads are not required)."""
    return chain_facts(settings)[0]


def chain_resources(settings: GraphicsSettings) -> tuple[str, ...]:
    """The resources the passes of the chain configured from ``settings`` write (what ``--aov`` can write), in
    the order the passes are added; pure planning, no device."""
    return chain_facts(settings)[1]


def _add_matte(graph: RenderGraph, inputs: tuple[str, ...], cryptomatte) -> None:
    """The selection mask from the Cryptomatte ranks (CryptomattePass), replacing any mask input."""
    ids, n_ranks = cryptomatte if cryptomatte is not None else ((0,), 1)  # (planning without a frame)
    if "cryptomatte" in inputs:
        graph.add_input("cryptomatte", channels=4, planes=n_ranks)
    graph.add_pass(CryptomattePass(ids, n_ranks))


def camera_needed(settings: GraphicsSettings) -> bool:
    """Whether the chain configured from ``settings`` has an enabled pass that places pixels in view space."""
    return chain_facts(settings)[2]


def _add_effects(graph: RenderGraph, settings: GraphicsSettings, customs: list, image: str, dtype: str,
                 display: bool) -> None:
    """EffectsPass (culled when every built-in is off), then each custom effect in order."""
    graph.add_pass(EffectsPass(settings, image=image, dtype=dtype, display=display))
    for k, fx in enumerate(customs):
        graph.add_pass(CustomEffectPass(fx, settings, image=image, dtype=dtype, name=f"CustomEffect{k}:{fx.name}",
                                        display=display))


def demo_aov_names(settings: GraphicsSettings, width: int, height: int) -> list[str]:
    """What ``clfx demo --aov`` may name: every resource of the demo chain's plan except the display output."""
    plan = configure_render_graph(RenderGraph(), settings, source="demo").plan(width, height)
    return [n for n in plan.resource_names() if n != "output"]
