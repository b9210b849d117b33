#!/usr/bin/env python3
"""Re-render the blender-small scene with Cycles at any size, optionally with overscan.

The blender-small frame (a 64x48 multipart EXR with camera.json) lists its scene as data: the floor, walls,
spheres, boxes, the emitting tube, materials, sun and world. This tool builds that scene in Blender (``bpy``,
Blender 5 as a Python module: a ~370 MB wheel, so it runs by hand, never in CI), renders Combined, Depth, Normal
and Ambient Occlusion (AO distance 1 m, camera.json's) at ``--size`` and writes a multipart EXR and its
camera.json beside it, in the shared file's conventions.

Overscan (``--overscan 1.5``): the render is widened - resolution and sensor width by the same factor, the focal
length kept - so that its centre is exactly the ``--size`` view, and the EXR is rewritten with that centre as
its display window and the whole render as its data window (OpenEXR's overscan, which V-Ray, Arnold and Nuke
write and clfx reads). This is the recipe for any Blender shot: widen the resolution and the sensor, then set the
display window (this tool, or Nuke's Reformat/crop, or ``oiiotool --fullsize``).

Usage (two environments: the render runs under bpy's Python, the rewrite under clfx's, which has OIIO):
``python tools/blender_scene.py --blender-python /path/to/bpy-env/bin/python --size 320x240 --overscan 1.5
-o out/``  writes out/gbuffer_320x240[_os1.5].exr and out/camera.json.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared" / "data" / "blender-small"
AO_DISTANCE = 1.0


def _material(bpy, name: str, spec: dict):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*spec.get("base_color", (0.8, 0.8, 0.8)), 1.0)
    bsdf.inputs["Metallic"].default_value = spec.get("metallic", 0.0)
    bsdf.inputs["Roughness"].default_value = spec.get("roughness", 0.5)
    return mat


def _checker(bpy, spec: dict):
    mat = bpy.data.materials.new("floor")
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes.get("Principled BSDF")
    bsdf.inputs["Metallic"].default_value = spec["metallic"]
    bsdf.inputs["Roughness"].default_value = spec["roughness"]
    checker = nt.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Color1"].default_value = (*spec["color_a"], 1.0)
    checker.inputs["Color2"].default_value = (*spec["color_b"], 1.0)
    checker.inputs["Scale"].default_value = 1.0 / spec["tile_m"]
    coord = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["Object"], checker.inputs["Vector"])
    nt.links.new(checker.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def _quad(bpy, name: str, corners, mat) -> None:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(corners, [], [(0, 1, 2, 3)])
    mesh.materials.append(mat)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)


def render(layout: dict, size: tuple[int, int], overscan: float, samples: int, out: Path) -> None:
    """Build the scene of ``layout`` (camera.json) and render it (runs under bpy)."""
    import bpy

    w, h = size
    fw, fh = round(w * overscan), round(h * overscan)
    if (fw - w) % 2 or (fh - h) % 2:
        raise SystemExit(f"--overscan {overscan} must widen {w}x{h} by an even number of pixels on each axis")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.cycles.filter_width = 0.01  # every sample through the pixel centre, as the shared file
    scene.cycles.max_bounces, scene.cycles.diffuse_bounces, scene.cycles.glossy_bounces = 8, 4, 4
    scene.cycles.sample_clamp_indirect = 10.0
    scene.render.resolution_x, scene.render.resolution_y = fw, fh
    scene.render.resolution_percentage = 100
    scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"  # (Blender 5: the multilayer EXR)
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.exr_codec = "ZIP"
    sc = layout["scene"]
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (*sc["world"]["color"], 1.0)
    bg.inputs["Strength"].default_value = sc["world"]["strength"]
    world.light_settings.distance = AO_DISTANCE
    scene.world = world
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_normal = layer.use_pass_ambient_occlusion = True
    mats = {k: _material(bpy, k, v) for k, v in sc["materials"].items()}
    fl, side, back = sc["floor"], sc["side_wall"], sc["back_wall"]
    (x0, x1), (y0, y1) = fl["x"], fl["y"]
    _quad(bpy, "floor", [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], _checker(bpy, fl["material"]))
    xs = float(side["plane"].split("=")[1])
    (sy0, sy1), (sz0, sz1) = side["y"], side["z"]
    _quad(bpy, "side_wall", [(xs, sy0, sz0), (xs, sy1, sz0), (xs, sy1, sz1), (xs, sy0, sz1)], mats["wall"])
    yb = float(back["plane"].split("=")[1])
    (bx0, bx1), (bz0, bz1) = back["x"], back["z"]
    _quad(bpy, "back_wall", [(bx0, yb, bz0), (bx1, yb, bz0), (bx1, yb, bz1), (bx0, yb, bz1)], mats["wall"])
    for sp in sc["spheres"]:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=128, ring_count=64, radius=sp["radius"],
                                             location=sp["centre"])
        obj = bpy.context.active_object
        bpy.ops.object.shade_smooth()
        obj.data.materials.append(mats[sp["material"]])
    for bx in sc["boxes"]:
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=bx["centre"], rotation=(0, 0, math.radians(bx["rot_z_deg"])))
        obj = bpy.context.active_object
        obj.scale = bx["size"]
        obj.data.materials.append(mats[bx["material"]])
    em = sc["emitter"]
    bpy.ops.mesh.primitive_cylinder_add(vertices=96, radius=em["radius"], depth=em["height"], location=em["centre"])
    bpy.ops.object.shade_smooth()
    glow = bpy.data.materials.new("emitter")
    glow.use_nodes = True
    node = glow.node_tree.nodes.get("Principled BSDF")
    node.inputs["Emission Color"].default_value = (*em["emission_color"], 1.0)
    node.inputs["Emission Strength"].default_value = em["emission_strength"]
    node.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    bpy.context.active_object.data.materials.append(glow)
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy, sun.angle, sun.color = sc["sun"]["strength"], math.radians(sc["sun"]["angle_deg"]), sc["sun"]["color"]
    sun_obj = bpy.data.objects.new("sun", sun)
    from mathutils import Vector

    sun_obj.rotation_euler = Vector(sc["sun"]["direction"]).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(sun_obj)
    cam = bpy.data.cameras.new("camera")
    cam.lens = layout["focal_length_mm"]
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = layout["sensor_width_mm"] * fw / w
    cam.clip_start, cam.clip_end = layout["clip_start"], layout["clip_end"]
    cam_obj = bpy.data.objects.new("camera", cam)
    cam_obj.location = layout["camera_location"]
    cam_obj.rotation_euler = layout["camera_rotation_euler_xyz_rad"]
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)


def set_display_window(path: Path, size: tuple[int, int]) -> None:
    """Rewrite a multipart EXR so that its centre ``size`` is the display window and the whole image the data
    window (runs under clfx's environment, with OpenImageIO)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    parts, k = [], 0
    while inp.seek_subimage(k, 0):
        spec = inp.spec()
        parts.append((oiio.ImageSpec(spec), inp.read_image(format="float")))
        k += 1
    inp.close()
    w, h = size
    specs = []
    for spec, _ in parts:
        fw, fh = spec.width, spec.height
        spec.x, spec.y = -(fw - w) // 2, -(fh - h) // 2
        spec.full_x, spec.full_y, spec.full_width, spec.full_height = 0, 0, w, h
        spec.set_format(oiio.FLOAT)
        specs.append(spec)
    tmp = path.with_suffix(".tmp.exr")
    outp = oiio.ImageOutput.create(str(tmp))
    if not outp.open(str(tmp), specs):
        raise SystemExit(f"cannot write {tmp}: {outp.geterror()}")
    for k, (spec, px) in enumerate(parts):
        if k and not outp.open(str(tmp), specs[k], "AppendSubimage"):
            raise SystemExit(f"cannot append part {k}: {outp.geterror()}")
        outp.write_image(px)
    outp.close()
    tmp.replace(path)


def write_camera(layout: dict, size: tuple[int, int], folder: Path) -> None:
    """camera.json for the display window ``size`` (intrinsics scaled from the shared 64x48 file)."""
    w, h = size
    cam = dict(layout)
    cam["resolution"] = [w, h]
    s = w / layout["resolution"][0]
    k = layout["intrinsics_px"]
    cam["intrinsics_px"] = dict(k, fx=k["fx"] * s, fy=k["fy"] * s, cx=w / 2, cy=h / 2)
    cam["files"] = {}
    (folder / "camera.json").write_text(json.dumps(cam, indent=1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="320x240", help="display window WxH (4:3, as the shared frame)")
    ap.add_argument("--overscan", type=float, default=1.0, help="data window / display window per axis")
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--layout", default=str(SHARED / "camera.json"), help="the blender-small camera.json")
    ap.add_argument("--blender-python", default=None, help="a Python with bpy (Blender 5) to render with")
    ap.add_argument("--render-only", default=None, help=argparse.SUPPRESS)  # (the bpy side: the EXR to write)
    ap.add_argument("-o", "--output", default="blender_scene", help="folder to write into")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    layout = json.loads(Path(args.layout).read_text())
    if args.render_only:
        render(layout, (w, h), args.overscan, args.samples, Path(args.render_only))
        return 0
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    exr = folder / (f"gbuffer_{w}x{h}" + (f"_os{args.overscan:g}" if args.overscan != 1.0 else "") + ".exr")
    cmd = [args.blender_python or sys.executable, str(Path(__file__).resolve()), "--size", args.size, "--overscan",
           str(args.overscan), "--samples", str(args.samples), "--layout", args.layout, "--render-only", str(exr)]
    subprocess.run(cmd, check=True)
    if args.overscan != 1.0:
        set_display_window(exr, (w, h))
    write_camera(layout, (w, h), folder)
    print(exr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
