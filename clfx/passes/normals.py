"""NormalsFromDepthPass: view-space normals reconstructed from depth (normals.cl)."""
from __future__ import annotations

from clfx.camera import Camera
from clfx.graph import F32, I32, Buf, Cam, Out, Pass, Resource, Step
from clfx.passes.view import DEPTH
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


class NormalsFromDepthPass(Pass):
    """View-space ``normals`` reconstructed from ``depth`` for inputs that have none (see normals.cl for
    the method and its quality: exact on planes, one-pixel errors at silhouettes)."""

    label = "normal reconstruction"
    needs_camera = True
    reads = (DEPTH,)
    writes = (Resource("normals", 4, "float32"),)

    def __init__(self, settings: GraphicsSettings, camera: Camera | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.camera = camera

    def steps(self, ctx: PassContext) -> list[Step]:
        out = ctx.output_desc("normals")
        args = {"depth": Buf("depth"), "w": I32(ctx.width), "h": I32(ctx.height), "out": Out("normals"),
                "cam": Cam(self.camera, self.name), "background": F32(self.settings.background_depth)}
        return [Step("normals_from_depth", ctx.grid(), args, kernel_file="normals.cl",
                     options=out.build_defines("OUT"))]
