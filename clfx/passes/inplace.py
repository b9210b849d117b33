"""SceneColorPass: the base of the passes that rewrite ``scene_color`` from their settings (motion blur, lens
distortion, glare)."""
from __future__ import annotations

from clfx.graph import Pass, Read, Resource
from clfx.settings import GraphicsSettings


class SceneColorPass(Pass):
    """Reads ``scene_color`` (and what a subclass adds to ``reads``) and writes a new version of it, float32."""

    reads = (Read("scene_color", channels=(4,)),)

    def __init__(self, settings: GraphicsSettings, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.writes = (Resource("scene_color", 4, "float32"),)
