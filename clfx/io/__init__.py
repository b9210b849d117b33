"""Reading G-buffers and writing finished frames through OpenImageIO: the I/O wing.

* :mod:`clfx.io.images` - opening an image file within its limits: parts, channels, windows, header attributes.
* :mod:`clfx.io.channels` - which channels hold which G-buffer role (renderer name patterns, overrides).
* :mod:`clfx.io.read` - a frame's G-buffer from its files (:func:`read_frame` with a :class:`ReadRequest`), environment maps, Cryptomatte.
* :mod:`clfx.io.write` - checked writing of frames and layers through a temporary.
* :mod:`clfx.io.describe` - ``clfx info``: what a file holds.

Reading (:func:`read_frame`): one or several files; every subimage (EXR part) is walked and channels are
found by name (Blender's ``ViewLayer.Combined.R``, ``ViewLayer.Depth.Z``, ``ViewLayer.Normal.X``; plain
``R G B A Z``; ``N.X``; ``normals.X``...). A file can be tagged with a role, ``depth=z.exr``, to take its
channels for that role. Pixel data covers the *data window*; it is placed into the *display window*
(outside the data window: colour 0, depth sky, normals 0, mask 0).

Policies (documented in docs/processing.md):

* colour from 8/16-bit integer files (PNG, JPEG, TIFF) is sRGB-encoded and decoded to linear; float files are
  scene-linear. Alpha: clfx works on associated (premultiplied) colour. A file that stores unassociated alpha
  (PNG always, by its specification; a TIFF whose ExtraSamples say so) is premultiplied after decoding; EXR
  is associated by its specification and read as it is. Writing, each format gets its own convention (EXR
  associated; PNG and TIFF unassociated, marked so in the TIFF; JPEG has no alpha). Normals from integer files are decoded as ``2 v - 1``. Depth must be a float channel.
* non-finite colour (NaN/Inf) is an error by default (``nonfinite="error"``); ``"repair"`` replaces NaN and
  -Inf with 0 and +Inf with 65504 and logs how many pixels it changed. Non-finite depth or normals mean sky.
* reflectivity (SSR mix, 1 channel, clamped to [0, 1]): a ``reflectivity``/``refl`` channel as it is, or a
  ``roughness`` channel as ``1 - roughness``. albedo (multiplies SSGI light): Blender's ``*.DiffCol``, or
  ``albedo``/``diffuse_albedo``/``basecolor`` RGB layers.
* normals: ``normals_space="auto"`` treats Blender's ``*.Normal`` and Arnold's ``N`` as world space (rotated
  into view space with the camera's world-to-camera matrix) and any other normal channel as view space.

Writing (:func:`write_image`): PNG/TIFF 8/16-bit, JPEG 8-bit, TIFF/EXR half or float. The file is written
under a temporary name in the target folder and renamed when complete, so a failed run never leaves a
truncated file under the final name and never overwrites a good one with partial data. Every step is checked
(OpenImageIO's return values *and* its error text; the temporary must open with the right size), the data is
synced before the rename and the folder after it; a failed write removes its temporary and raises
:class:`InputError`. JPEG is the exception: libjpeg ends the process on a short write, so a JPEG is written only
where the folder has room for it uncompressed.
"""
from __future__ import annotations

import OpenImageIO as oiio  # (the module the I/O wing writes through: ``clfx.io.oiio``, as before the split)

from clfx.io.channels import CANDIDATES
from clfx.io.describe import describe_file
from clfx.io.images import HALF_MAX, ROLES, SKY_DEPTH, ImageFile, Part, display_size, header_attributes, image_size, \
    oiio_error, read_image_file
from clfx.io.read import Frame, ReadRequest, check_roles, display_window, parse_input_spec, read_cryptomatte, \
    read_environment, read_frame, srgb_decode
from clfx.io.write import ASSOCIATED_FORMATS, check_output_path, default_bits, output_problem, png_structure_problem, \
    resize_bilinear, write_image, write_layers

__all__ = ["ASSOCIATED_FORMATS", "CANDIDATES", "HALF_MAX", "ROLES", "SKY_DEPTH", "Frame", "ImageFile", "Part",
           "check_output_path", "check_roles", "default_bits", "display_window", "describe_file", "display_size", "header_attributes",
           "image_size", "oiio", "oiio_error", "output_problem", "parse_input_spec", "png_structure_problem", "ReadRequest",
           "read_cryptomatte",
           "read_environment", "read_frame", "read_image_file", "resize_bilinear", "srgb_decode", "write_image",
           "write_layers"]
