#!/usr/bin/env python3
"""Cross-check of clfx's reference renderer against Blender's Cycles on the same analytic demo scene.

Builds the demo scene of clfx_scene.h in Blender (``bpy``, Blender as a Python module: a ~370 MB wheel, so
this runs by hand, never in CI), renders Cycles' ambient-occlusion pass with the demo camera, and compares it
with ``clfx reference ao`` of the same size: Pearson r and MAE over pixels that both see as surface.
Coordinates: clfx's world is +Y up, Blender's +Z up; a clfx point (x, y, z) is Blender's (x, -z, y).

Usage (in an environment with bpy and clfx): ``python tools/cycles_reference.py [--size 160x90] [--samples 512]``
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

SPHERES = [((-1.3, 0.55, 1.2), 0.55), ((1.3, 0.8, -3.0), 0.8), ((-2.2, 0.6, -8.5), 0.6), ((2.3, 1.7, -7.5), 0.45)]
BOXES = [((-0.4, 0.0, -7.1), (0.8, 1.2, -5.9)), ((3.0, 0.0, -1.5), (4.0, 1.0, -0.5))]
EYE, TARGET, FOV_Y = (0.0, 1.5, 5.5), (0.0, 0.9, -4.0), 50.0


def to_blender(p):
    x, y, z = p
    return (x, -z, y)


def build_scene(bpy, w: int, h: int, samples: int, ao_distance: float) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01  # sample pixel centres, as clfx's reference does
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.world = bpy.data.worlds.new("world")
    scene.world.light_settings.distance = ao_distance
    scene.view_layers[0].use_pass_ambient_occlusion = True

    def quad(name, corners):
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([to_blender(c) for c in corners], [], [(0, 1, 2, 3)])
        scene.collection.objects.link(bpy.data.objects.new(name, mesh))

    quad("floor", [(-4, 0, -12), (4, 0, -12), (4, 0, 6), (-4, 0, 6)])
    quad("left", [(-4, 0, -12), (-4, 3.5, -12), (-4, 3.5, 6), (-4, 0, 6)])
    quad("right", [(4, 0, -12), (4, 3.5, -12), (4, 3.5, 6), (4, 0, 6)])
    quad("back", [(-4, 0, -12), (4, 0, -12), (4, 3.5, -12), (-4, 3.5, -12)])
    for k, (c, r) in enumerate(SPHERES):
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=6, radius=r, location=to_blender(c))
        bpy.context.object.name = f"sphere{k}"
        bpy.ops.object.shade_smooth()
    for k, (lo, hi) in enumerate(BOXES):
        centre = tuple((a + b) / 2 for a, b in zip(lo, hi))
        size = tuple(b - a for a, b in zip(lo, hi))
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=to_blender(centre))
        bpy.context.object.scale = (size[0], size[2], size[1])
    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = math.radians(FOV_Y)
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = to_blender(EYE)
    direction = np.subtract(to_blender(TARGET), to_blender(EYE))
    from mathutils import Vector

    cam.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam


def render_ao(w: int, h: int, samples: int, ao_distance: float) -> np.ndarray:
    import bpy
    import OpenImageIO as oiio

    build_scene(bpy, w, h, samples, ao_distance)
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "ao.exr")
        settings = bpy.context.scene.render.image_settings
        if hasattr(settings, "media_type"):  # Blender 5: choose the multilayer media type first
            settings.media_type = "MULTI_LAYER_IMAGE"
        settings.file_format = "OPEN_EXR_MULTILAYER"
        bpy.context.scene.render.filepath = out
        bpy.ops.render.render(write_still=True)
        inp = oiio.ImageInput.open(out)
        k, seen = 0, []
        while inp.seek_subimage(k, 0):
            names = list(inp.spec().channelnames)
            hit = [i for i, n in enumerate(names) if n.endswith(("AO.R", "Ambient Occlusion.R"))]
            if hit:
                px = inp.read_image(format="float")
                inp.close()
                return np.asarray(px)[..., hit[0]]
            k += 1
            seen.extend(names)
    raise SystemExit(f"the render has no AO pass; channels: {', '.join(seen)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="160x90")
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--ao-distance", type=float, default=1.0)
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    cycles = render_ao(w, h, a.samples, a.ao_distance)

    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.passes.demo_scene import DemoScenePass
    from clfx.passes.reference import ReferencePass

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    g.add_pass(ReferencePass("ao", ao_distance=a.ao_distance, spp=1024))
    g.add_output("reference")
    g.add_output("object_id")
    res = g.compile(Runtime.create(), w, h).execute()
    ref = res["reference"][..., 0]
    m = (res["object_id"] > 0) & (res["reference"][..., 3] > 0) & (cycles > 0)
    a_, b_ = ref[m] - ref[m].mean(), cycles[m] - cycles[m].mean()
    r = float((a_ * b_).sum() / np.sqrt((a_ * a_).sum() * (b_ * b_).sum()))
    print(f"clfx reference AO vs Cycles {a.samples} spp AO pass, {w}x{h}, AO distance {a.ao_distance} m, "
          f"{int(m.sum())} surface pixels: Pearson r {r:.3f}, MAE {np.abs(ref[m] - cycles[m]).mean():.4f}, "
          f"mean {ref[m].mean():.3f} vs {cycles[m].mean():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
