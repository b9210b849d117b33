"""Which channels hold which G-buffer role: the name patterns of each renderer (Blender, Arnold, V-Ray, plain
R G B A Z...), overridden by a layer name or a role tag."""
from __future__ import annotations

import logging
import re

from clfx.io.images import ImageFile

log = logging.getLogger(__name__)


def _layer_names(f: ImageFile, pattern: str) -> list[str]:
    """Layer prefixes (``ViewLayer.Combined``) of channels whose last component matches ``pattern``."""
    seen = []
    for n in f.channel_names():
        if "." in n:
            prefix, last = n.rsplit(".", 1)
            if re.fullmatch(pattern, last, re.IGNORECASE) and prefix not in seen:
                seen.append(prefix)
    return seen


def _color_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "RGBA"], [f"{override}.{c}" for c in "RGB"],
                [f"{override}.{c}" for c in ("red", "green", "blue", "alpha")],
                [f"{override}.{c}" for c in ("red", "green", "blue")]]
    cands = [list("RGBA"), list("RGB")]
    for layer in _layer_names(f, "R"):
        if re.search(r"combined|beauty|rgba|color|colour", layer, re.IGNORECASE):
            cands += [[f"{layer}.{c}" for c in "RGBA"], [f"{layer}.{c}" for c in "RGB"]]
    if f.role == "color":
        cands += [["Y"], ["Y", "A"]]
    # no beauty at all: a Cryptomatte layer's preview colour (read_frame says so in a warning)
    for layer in sorted({str(v) for k, v in f.attrs.items() if str(k).lower().endswith("/name")
                         and str(k).lower().startswith("cryptomatte/")}):
        cands += [[f"{layer}.{c}" for c in "RGB"], [f"{layer}.{c}" for c in ("red", "green", "blue")]]
    return cands


def _depth_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.Z"], [f"{override}.V"]]
    cands = [["Z"], ["depth.Z"], ["depth"], ["Depth"], ["Depth.Z"]]
    cands += [[f"{layer}.Z"] for layer in _layer_names(f, "Z") if re.search(r"depth", layer, re.IGNORECASE)]
    if f.role == "depth":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _normal_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "XYZ"], [f"{override}.{c}" for c in "xyz"],
                [f"{override}.{c}" for c in "RGB"]]
    cands = [["N.X", "N.Y", "N.Z"], ["N.x", "N.y", "N.z"], ["normals.X", "normals.Y", "normals.Z"],
             ["normal.X", "normal.Y", "normal.Z"], ["Normal.X", "Normal.Y", "Normal.Z"]]
    cands += [[f"{layer}.{c}" for c in "XYZ"] for layer in _layer_names(f, "X")
              if re.search(r"normal", layer, re.IGNORECASE)]
    if f.role == "normals":
        cands += [list("RGB"), list("XYZ")]
    return cands


def _mask_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.R"], [f"{override}.Y"], [f"{override}.A"]]
    cands = [["mask"], ["selection"], ["selection_mask"], ["mask.R"], ["mask.Y"]]
    if f.role == "mask":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _reflectivity_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.R"], [f"{override}.Y"], [f"{override}.V"]]
    cands = [[n] for n in ("reflectivity", "Reflectivity", "refl", "roughness", "Roughness")]
    cands += [[n] for n in f.channel_names() if re.search(r"\.(reflectivity|roughness)(\.[RVY])?$", n, re.IGNORECASE)]
    if f.role == "reflectivity":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _albedo_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[f"{override}.{c}" for c in "RGB"]]
    cands = [[f"{layer}.{c}" for c in "RGB"] for layer in _layer_names(f, "R")
             if re.search(r"(^|\.)(diffcol|albedo|diffuse_albedo|basecolor|base_color)$", layer, re.IGNORECASE)]
    if f.role == "albedo":
        cands += [list("RGB")]
    return cands


def _ids_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    if override:
        return [[override], [f"{override}.X"], [f"{override}.R"], [f"{override}.V"]]
    cands = [[n] for n in ("object_id", "ObjectID", "id", "IndexOB", "objectId")]
    cands += [[n] for n in f.channel_names() if re.search(r"\.(IndexOB|IndexMA|object_?id)(\.[XRV])?$", n, re.IGNORECASE)]
    if f.role == "ids":
        cands += [["R"], ["Y"], ["A"]] + [[n] for n in f.channel_names()[:1]]
    return cands


def _motion_candidates(f: ImageFile, override: str | None) -> list[list[str]]:
    """Blender's Vector pass (``*.Vector.X/Y``), Arnold's ``motionvector`` AOV (``.R/G`` or ``.X/Y``), or the
    two first channels of a file given as ``motion=``."""
    if override:
        return [[f"{override}.{a}", f"{override}.{b}"] for a, b in ("XY", "RG", "xy", "UV")]
    cands = [[f"{layer}.X", f"{layer}.Y"] for layer in _layer_names(f, "X")
             if re.search(r"(^|\.)vector$", layer, re.IGNORECASE)]
    for layer in ("motionvector", "motion_vector", "MotionVector", "motion"):
        cands += [[f"{layer}.{a}", f"{layer}.{b}"] for a, b in ("RG", "XY", "xy")]
    if f.role == "motion":
        cands += [["R", "G"], ["X", "Y"], ["u", "v"]] + ([f.channel_names()[:2]] if len(f.channel_names()) >= 2 else [])
    return cands


CANDIDATES = {"motion": _motion_candidates, "ids": _ids_candidates, "color": _color_candidates, "depth": _depth_candidates, "normals": _normal_candidates,
               "mask": _mask_candidates, "reflectivity": _reflectivity_candidates, "albedo": _albedo_candidates}
