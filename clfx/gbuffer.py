"""The G-buffer vocabulary: one table of the roles a frame can provide, by role and by graph resource name.

A *role* is what a user names on the command line (``depth=z.exr``, ``--depth NAME``) and what
:func:`clfx.io.read_frame` fills; the *resource* is the graph input the passes ``Read``. Every list of
G-buffer names in clfx (the CLI's role tags, the frame reader, the chain's graph inputs, the error that says
how to supply a missing one) comes from :data:`ROLES`.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Role:
    """One G-buffer channel: role name, graph resource, channel count, and how a user supplies it."""

    role: str  # command-line tag and Frame attribute: color, depth, ...
    resource: str  # graph input name: scene_color, depth, ...
    channels: int  # storage channels of the graph input (3-channel data is padded to 4)
    what: str  # "a depth channel (linear view depth)"
    give: str  # how to give one: "e.g. depth=z.exr or --depth NAME"


ROLES: tuple[Role, ...] = (
    Role("color", "scene_color", 4, "a colour channel (scene-linear RGBA)", "e.g. color=beauty.exr or --color LAYER"),
    Role("depth", "depth", 1, "a depth channel (linear view depth)", "e.g. depth=z.exr or --depth NAME"),
    Role("normals", "normals", 4, "view- or world-space normals",
         "a normals channel, e.g. --normals NAME; or --reconstruct-normals to derive them from depth"),
    Role("mask", "selection_mask", 1, "a selection mask channel", "--mask NAME or mask=file.exr"),
    Role("reflectivity", "reflectivity", 1, "a reflectivity channel", "--reflectivity NAME or reflectivity=file.exr"),
    Role("albedo", "albedo", 4, "an albedo layer", "--albedo LAYER or albedo=file.exr"),
    Role("ids", "object_id", 1, "an object-id channel", "--ids NAME or ids=file.exr"),
    Role("motion", "motion", 2, "a motion-vector pass (temporal accumulation and motion blur follow it)",
         "--motion LAYER or motion=file.exr"),
)

#: what a motion-vector pass holds (docs/processing.md): y-up: (x, y) = where the pixel is now minus where it was
#: in the previous frame, in pixels, y pointing up (Blender's Vector pass: its first two channels; Arnold's
#: motionvector is read alike); y-down: the same with y pointing down (clfx's own axes)
MOTION_CONVENTIONS = ("y-up", "y-down")
#: the space a normals channel is in (auto: Blender's *.Normal and Arnold's N are world space, others view)
NORMALS_SPACES = ("auto", "view", "world")
#: what NaN or Inf in a colour input does: fail the frame, or repair it (NaN, -Inf -> 0; +Inf -> 65504)
NONFINITE_POLICIES = ("error", "repair")
#: how AOVs are written: as layers of one OUT.aovs.exr, or a file OUT.NAME.exr each
AOV_FILE_MODES = ("layers", "separate")

BY_ROLE: dict[str, Role] = {r.role: r for r in ROLES}
BY_RESOURCE: dict[str, Role] = {r.resource: r for r in ROLES}

#: role tags accepted on the command line besides the role names
ROLE_ALIASES = {"colour": "color"}

#: every G-buffer graph input, in table order
RESOURCES: tuple[str, ...] = tuple(r.resource for r in ROLES)


def role_of(resource: str) -> str:
    """The role that supplies graph input ``resource`` (the resource name itself when it is no G-buffer role)."""
    r = BY_RESOURCE.get(resource)
    return r.role if r else resource


def input_channels(resource: str) -> int:
    """Storage channels of a graph input (4 for a name outside the table)."""
    r = BY_RESOURCE.get(resource)
    return r.channels if r else 4
