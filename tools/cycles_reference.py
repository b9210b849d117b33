#!/usr/bin/env python3
"""Cross-check of clfx's reference renderer against Blender's Cycles on the same analytic demo scene.

Builds the demo scene of clfx_scene.h in Blender (``bpy``, Blender as a Python module: a ~370 MB wheel, so
this runs by hand, never in CI), renders Cycles' ambient-occlusion pass with the demo camera, and compares it
with ``clfx reference ao`` of the same size: Pearson r and MAE over pixels that both see as surface.
With ``--dof F_STOP`` it checks the thin lens too: Cycles' AO pass with the camera's depth of field on (an AO
image seen through the lens; no lighting model is involved, so both renderers compute the same thing) against
``clfx reference dof_ao`` with the same lens (50 mm, 24 mm sensor, focus 5 m, as tools/quality.py scores DoF),
over all pixels, with the pinhole AO image as the baseline that shows how large the lens effect is.
Coordinates: clfx's world is +Y up, Blender's +Z up; a clfx point (x, y, z) is Blender's (x, -z, y).

Usage (in an environment with bpy and clfx):
``python tools/cycles_reference.py [--size 160x90] [--samples 512] [--dof 1.8]``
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


def set_lens(bpy, radius: float, focus: float) -> None:
    """Depth of field on the scene camera: Cycles' aperture radius is lens / (2 f-stop) (Blender's
    blender/camera.cpp), so the f-stop that gives clfx's aperture radius is lens / (2 radius)."""
    cam = bpy.context.scene.camera.data
    cam.dof.use_dof = True
    cam.dof.focus_distance = focus
    cam.dof.aperture_blades = 0  # a round aperture, as clfx's lens disc
    cam.dof.aperture_fstop = (cam.lens / 1000.0) / (2.0 * radius)


def render_ao(w: int, h: int, samples: int, ao_distance: float, lens: tuple[float, float] | None = None) -> np.ndarray:
    import bpy
    import OpenImageIO as oiio

    build_scene(bpy, w, h, samples, ao_distance)
    if lens is not None:
        set_lens(bpy, *lens)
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


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a_, b_ = a - a.mean(), b - b.mean()
    return float((a_ * b_).sum() / np.sqrt((a_ * a_).sum() * (b_ * b_).sum()))


def _slope(a: np.ndarray, b: np.ndarray) -> float:
    """Least-squares slope of a on b through the origin (b should be the less noisy of the two)."""
    return float((a * b).sum() / (b * b).sum())


def _clfx(w: int, h: int, passes) -> dict:
    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.passes.demo_scene import DemoScenePass

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for p in passes:
        g.add_pass(p)
    g.add_output("reference")
    g.add_output("object_id")
    return g.compile(Runtime.create(), w, h).execute()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="160x90")
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--ao-distance", type=float, default=1.0)
    ap.add_argument("--dof", type=float, default=None, metavar="F_STOP",
                    help="also check the thin lens: Cycles' AO pass with depth of field at this f-stop")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    from clfx.passes.reference import ReferencePass

    cycles = render_ao(w, h, a.samples, a.ao_distance)
    res = _clfx(w, h, [ReferencePass("ao", ao_distance=a.ao_distance, spp=1024)])
    ref = res["reference"][..., 0]
    m = (res["object_id"] > 0) & (res["reference"][..., 3] > 0) & (cycles > 0)
    print(f"clfx reference AO vs Cycles {a.samples} spp AO pass, {w}x{h}, AO distance {a.ao_distance} m, "
          f"{int(m.sum())} surface pixels: Pearson r {_pearson(ref[m], cycles[m]):.3f}, "
          f"MAE {np.abs(ref[m] - cycles[m]).mean():.4f}, mean {ref[m].mean():.3f} vs {cycles[m].mean():.3f}")
    if a.dof is None:
        return 0
    from clfx.passes.demo_scene import demo_camera
    from clfx.passes.reference import lens_radius
    from clfx.settings import GraphicsSettings

    s = GraphicsSettings()
    s.depth_of_field.enabled = s.depth_of_field.physical = True
    s.depth_of_field.f_stop, s.depth_of_field.focus_distance = a.dof, 5.0
    radius, focus = lens_radius(s, demo_camera(w, h))
    lensed = render_ao(w, h, a.samples, a.ao_distance, (radius, focus))
    mine = _clfx(w, h, [ReferencePass("dof_ao", s, ao_distance=a.ao_distance, spp=4096)])["reference"][..., 0]
    pin = np.where(cycles > 0, cycles, 0.0)
    mine_pin = np.where(res["object_id"] > 0, ref, 0.0)
    moved = np.abs(pin - lensed) > 0.05  # where the lens visibly changes the image: silhouettes, mostly
    print(f"thin lens f/{a.dof:g} (aperture radius {radius * 1000:.2f} mm, focus {focus:g} m), {w}x{h}: "
          f"clfx dof_ao vs Cycles AO with DoF over all pixels: Pearson r {_pearson(mine, lensed):.4f}, "
          f"MAE {np.abs(mine - lensed).mean():.4f} (the lens effect itself, Cycles pinhole vs DoF: MAE "
          f"{np.abs(pin - lensed).mean():.4f}); where the lens changes the image by > 0.05 ({int(moved.sum())} "
          f"pixels): MAE {np.abs(mine - lensed)[moved].mean():.4f} vs lens effect {np.abs(pin - lensed)[moved].mean():.4f}; "
          f"the change the lens makes, clfx vs Cycles: Pearson r {_pearson(mine - mine_pin, lensed - pin):.4f}, "
          f"slope of Cycles' change on clfx's {_slope(lensed - pin, mine - mine_pin):.3f} (1: the same aperture)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
