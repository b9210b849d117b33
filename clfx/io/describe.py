"""``clfx info``: what a file holds (parts, channels, roles found, camera, Cryptomatte layers); and the bilinear
resize the contact sheet uses."""
from __future__ import annotations

import logging
from pathlib import Path

import OpenImageIO as oiio

from clfx.camera import header_writer
from clfx.cryptomatte import layers_from_header
from clfx.errors import InputError, printable, shown
from clfx.files import check_input_file
from clfx.io.images import oiio_error
from clfx.io.write import CAMERA_ATTRS

log = logging.getLogger(__name__)


def describe_file(path: str | Path) -> str:
    """What ``clfx info`` prints: parts, channels, formats, windows and camera-like attributes."""
    path = str(path)
    check_input_file(path)
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise InputError(f"{shown(path)}: cannot open: {oiio_error() or 'unknown format or unreadable header'}")
    lines = [f"{shown(path)}: format {inp.format_name()}"]
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            s = inp.spec()
            name = s.getattribute("name") or "-"
            lines.append(f"  part {sub}: {name}{'  (deep)' if s.deep else ''}")
            fmts = [str(f) for f in s.channelformats] if s.channelformats else [str(s.format)] * s.nchannels
            lines.append("    channels: " + ", ".join(f"{n} ({t})" for n, t in zip(s.channelnames, fmts)))
            lines.append(f"    data window: {s.width}x{s.height} at ({s.x}, {s.y});  "
                         f"display window: {s.full_width}x{s.full_height} at ({s.full_x}, {s.full_y})")
            comp = s.getattribute("compression")
            if comp:
                lines.append(f"    compression: {comp}")
            for attr in s.extra_attribs:
                if attr.name.lower() in {a.lower() for a in CAMERA_ATTRS} or attr.name.lower().startswith("camera"):
                    lines.append(f"    {attr.name}: {attr.value}")
            attrs = {a.name: a.value for a in s.extra_attribs}
            if any(k.lower().startswith(("worldtocamera", "cameratransform")) for k in attrs):
                w = header_writer({k.lower(): v for k, v in attrs.items()})
                lines.append(f"    header camera convention: {w.label} ({w.camera_space})")
            lines += _describe_cryptomatte(attrs, list(s.channelnames), path)
            sub += 1
    finally:
        inp.close()
    return "\n".join(lines)


def _describe_cryptomatte(attrs: dict, channels: list[str], path: str) -> list[str]:
    """``clfx info``'s lines of each Cryptomatte layer: ranks, manifest, every name with its id (or the problem)."""
    lines = []
    for layer in layers_from_header(attrs, channels, path):
        if layer.problem:
            lines.append(f"    cryptomatte layer {layer.name}: cannot be used: {layer.problem}")
            continue
        names = layer.manifest or {}
        where = "header" if layer.manifest_source == "header" else layer.manifest_source or "no manifest"
        lines.append(f"    cryptomatte layer {layer.name}: {len(layer.ranks)} ranks ({2 * len(layer.ranks)} ids a "
                     f"pixel), manifest ({where}): {len(names)} names (--matte NAME --matte-layer {layer.name})")
        lines += [f"      {printable(n)}  {bits:08x}" for n, bits in sorted(names.items())]
    return lines
