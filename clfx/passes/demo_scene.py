"""DemoScenePass: renders the built-in analytic scene into a G-buffer on the device."""
from __future__ import annotations

from clfx.camera import Camera
from clfx.errors import SettingsError
from clfx.gbuffer import RESOURCES
from clfx.graph import F32, I32, Cam, Const, Out, Pass, Resource, Step
from clfx.plan import PassContext

#: resources the demo scene writes: the whole G-buffer (a still scene: no motion vectors, the cameras say it all),
#: in the order of demo_scene_render's parameters
DEMO_OUTPUTS = ("scene_color", "depth", "normals", "selection_mask", "object_id", "reflectivity", "albedo")
assert set(DEMO_OUTPUTS) == set(RESOURCES) - {"motion"}

#: the selected object (the near blue sphere) has this id in ``object_id``
DEMO_SELECTED_ID = 10


def demo_camera(width: int, height: int) -> Camera:
    """The demo scene's camera: 50 degree vertical FOV, eye at 1.5 m, looking slightly down the room."""
    return Camera.look_at(width, height, 50.0, eye=(0.0, 1.5, 5.5), target=(0.0, 0.9, -4.0))


class DemoScenePass(Pass):
    """Writes ``scene_color`` (RGBA HDR), ``depth`` (linear view depth, sky 1e10), ``normals`` (view space),
    ``selection_mask`` (the near sphere), ``object_id``, ``reflectivity`` (the floor's is
    ``floor_reflectivity``, spheres 0.15, the rest 0; SsrPass output is mixed in by it) and ``albedo``
    (what SSGI light is multiplied by) for the frame size the graph is compiled for.

    A room with a checker floor, red and green side walls and a back wall (concave corners), spheres and
    boxes at near/mid/far depths and an emissive sphere of radiance (24, 14, 6). See demo_scene.cl.
    """

    def __init__(self, camera: Camera | None = None, dtype: str = "float32", name: str | None = None,
                 floor_reflectivity: float = 0.5) -> None:
        super().__init__(name)
        self.camera = camera
        if not 0.0 <= floor_reflectivity <= 1.0:
            raise SettingsError(f"floor_reflectivity must be in [0, 1]; got {floor_reflectivity}")
        self.floor_reflectivity = floor_reflectivity
        self.writes = (
            Resource("scene_color", 4, dtype),
            Resource("depth", 1, "float32"),
            Resource("normals", 4, dtype),
            Resource("selection_mask", 1, dtype),
            Resource("object_id", 1, "float32"),
            Resource("reflectivity", 1, dtype),
            Resource("albedo", 4, dtype),
        )

    def camera_for(self, width: int, height: int) -> Camera:
        """The pass's camera for the frame (the demo camera when it has none)."""
        return Cam(self.camera or demo_camera, self.name).camera_for(width, height)

    def steps(self, ctx: PassContext) -> list[Step]:
        cam = self.camera_for(ctx.width, ctx.height)
        prefixes = ("COLOR", "DEPTH", "NORMALS", "MASK", "ID", "REFL", "ALBEDO")
        params = ("color", "depth", "normals", "mask", "ids", "refl", "albedo")
        opts = ()
        for name, prefix in zip(DEMO_OUTPUTS, prefixes):
            opts += ctx.desc(name).build_defines(prefix)
        args = {param: Out(name) for param, name in zip(params, DEMO_OUTPUTS)}
        args.update({"width": I32(ctx.width), "height": I32(ctx.height), "fx": F32(cam.fx), "fy": F32(cam.fy),
                     "cx": F32(cam.cx), "cy": F32(cam.cy), "c2w": Const(cam.c2w_array(), "camera to world"),
                     "floor_reflectivity": F32(self.floor_reflectivity)})
        return [Step("demo_scene_render", ctx.grid(), args, kernel_file="demo_scene.cl", options=opts)]


#: size of the demo's environment map (lat-long, 2:1)
DEMO_ENVIRONMENT_SIZE = (512, 256)


class DemoEnvironmentPass(Pass):
    """Writes ``environment``: the demo scene's sky as a lat-long RGBA map (clfx_view.h's convention, world
    +Y up), which SsrPass reflects where its march finds nothing. Culled when nothing reads it."""

    writes = (Resource("environment", 4, "float32", size=DEMO_ENVIRONMENT_SIZE),)

    def steps(self, ctx: PassContext) -> list[Step]:
        w, h = DEMO_ENVIRONMENT_SIZE
        return [Step("demo_scene_environment", (w, h), {"out": Out("environment"), "w": I32(w), "h": I32(h)},
                     kernel_file="demo_scene.cl")]
