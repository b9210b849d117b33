"""ReferencePass: the ray-traced reference of the demo scene (reference.cl) - ground truth for the
screen-space passes, and ``clfx reference ao|dof|dof_ao|reflections|gi``.

Modes and what they write (see reference.cl for the exact definitions):

* ``ao`` -> ``reference`` = (ao, ao, ao, surface): Cycles' AO pass (cosine-weighted rays, hit within
  ``ao_distance`` = occluded, 1 = open), compared with SSAO/GTAO visibility;
* ``dof`` -> ``scene_color``: HDR colour through a thin lens sampled over its aperture (f-stop, focal length,
  sensor height and focus distance of ``depth_of_field``, or the camera's own lens), compared with
  DepthOfFieldPass in physical mode;
* ``dof_ao`` -> ``reference`` = (ao, ao, ao, 1): Cycles' AO pass seen through the same thin lens (sky 0, as in
  Cycles); it needs no lighting model, so a production path tracer can render the same image - the lens
  cross-check of ``tools/cycles_reference.py --dof``;
* ``reflections`` -> ``reference`` = (mirror radiance, visible): what SSR should find, and where a
  screen-space march can find it at all;
* ``gi`` -> ``reference`` = (E, surface): one-bounce diffuse indirect light (indirect = albedo * E), compared
  with SSGI.
"""
from __future__ import annotations

import numpy as np

from clfx.camera import Camera
from clfx.errors import SettingsError
from clfx.graph import F32, I32, U32, Cam, Const, Out, Pass, RenderGraph, Resource, Step
from clfx.passes.demo_scene import demo_camera
from clfx.passes.dof import MM_PER_UNIT, lens
from clfx.passes.postprocess import PostProcessPass
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings

MODES = ("ao", "dof", "dof_ao", "reflections", "gi")
#: samples per pixel by default: enough that the reference's own noise is far below what it measures
#: (tools/quality.py --convergence prints the error against a 16x denser render)
DEFAULT_SPP = {"ao": 512, "dof": 512, "dof_ao": 2048, "reflections": 1, "gi": 512}


def lens_radius(settings: GraphicsSettings, camera: Camera) -> tuple[float, float]:
    """(aperture radius in view units, focus distance) of the thin lens whose circle of confusion in pixels is
    the one DepthOfFieldPass computes in physical mode: 0.5 A F |z - s| / (z (s - F)) * H / sensor, A = F / N.

    A lens point at radius R moves a point at depth z by fx R |z - s| / (z s) pixels on screen, so
    R = 0.5 A F s H / ((s - F) sensor fx).
    """
    f_stop, focal_mm, sensor_mm = lens(settings, camera)
    focal, sensor = focal_mm / MM_PER_UNIT, sensor_mm / MM_PER_UNIT
    focus = settings.depth_of_field.focus_distance
    if camera is not None and getattr(camera, "focus_distance", None):
        focus = float(camera.focus_distance)
    if focus <= focal:
        raise SettingsError(f"reference dof: focus distance {focus} m must exceed the focal length {focal_mm} mm")
    aperture = focal / f_stop
    return 0.5 * aperture * focal * focus * camera.height / ((focus - focal) * sensor * camera.fx), focus


class ReferencePass(Pass):
    """The demo scene ray traced for one reference ``mode`` (see the module docstring)."""

    def __init__(self, mode: str, settings: GraphicsSettings | None = None, camera: Camera | None = None,
                 spp: int | None = None, ao_distance: float = 1.0, seed: int = 0, name: str | None = None) -> None:
        super().__init__(name or f"ReferencePass:{mode}")
        if mode not in MODES:
            raise SettingsError(f"reference mode must be one of {', '.join(MODES)}; got {mode!r}")
        spp = DEFAULT_SPP[mode] if spp is None else int(spp)
        if not 1 <= spp <= 1 << 20:
            raise SettingsError(f"--spp must be between 1 and {1 << 20}; got {spp}")
        if not ao_distance > 0.0:
            raise SettingsError(f"--ao-distance must be positive; got {ao_distance}")
        self.mode, self.spp, self.ao_distance, self.seed = mode, spp, float(ao_distance), int(seed)
        self.settings = settings or GraphicsSettings()
        self.camera = camera
        self.output = "scene_color" if mode == "dof" else "reference"
        self.writes = (Resource(self.output, 4, "float32"),)

    def steps(self, ctx: PassContext) -> list[Step]:
        cam = Cam(self.camera or demo_camera, self.name).camera_for(ctx.width, ctx.height)
        args = {"out": Out(self.output), "w": I32(ctx.width), "h": I32(ctx.height), "cam": Cam(cam, self.name),
                "c2w": Const(cam.c2w_array(), "camera to world")}
        if self.mode == "ao":
            args.update({"spp": I32(self.spp), "ao_distance": F32(self.ao_distance), "seed": U32(self.seed)})
        elif self.mode == "dof":
            radius, focus = lens_radius(self.settings, cam)
            args.update({"spp": I32(self.spp), "lens_radius": F32(radius), "focus": F32(focus),
                         "seed": U32(self.seed)})
        elif self.mode == "dof_ao":
            radius, focus = lens_radius(self.settings, cam)
            args.update({"spp": I32(self.spp), "lens_radius": F32(radius), "focus": F32(focus),
                         "ao_distance": F32(self.ao_distance), "seed": U32(self.seed)})
        elif self.mode == "gi":
            args.update({"spp": I32(self.spp), "seed": U32(self.seed)})
        return [Step(f"reference_{self.mode}", ctx.grid(), args, kernel_file="reference.cl")]


def render_reference(runtime, settings: GraphicsSettings, mode: str, width: int, height: int, *, spp: int | None = None,
                     ao_distance: float = 1.0, seed: int = 0, display: bool = False, dither_bits: int = 0,
                     camera: Camera | None = None):
    """``clfx reference``: the ray-traced ``mode`` of the demo scene on ``runtime`` (seen by ``camera``, default the
    demo's own), as (image, alpha, spp).
    ``display``: for an 8/16-bit file - dof through PostProcess (tonemapped, encoded; alpha unassociated), the
    other modes clamped to [0, 1] with alpha 1; else the values themselves (alpha associated)."""
    graph = RenderGraph()
    ref = graph.add_pass(ReferencePass(mode, settings, camera=camera, spp=spp, ao_distance=ao_distance, seed=seed))
    name = ref.output
    if mode == "dof" and display:
        graph.add_pass(PostProcessPass(settings, dither_bits=dither_bits))
        name = "output"
    graph.add_output(name)
    image = graph.compile(runtime, width, height).execute()[name]
    if display and name == "reference":
        image = np.clip(image, 0.0, 1.0)
        image[..., 3] = 1.0
    return image, "unassociated" if name == "output" else "associated", ref.spp
