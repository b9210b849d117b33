"""The frame a tune session works on (a job's frame, decoded and reduced), and the command line that
reproduces its settings."""
from __future__ import annotations

import json
import logging
import shlex
import tempfile
from pathlib import Path

from clfx.batch import BatchRunner
from clfx.cryptomatte import CryptomatteError
from clfx.errors import InputError, UsageError
from clfx.io import parse_input_spec, read_cryptomatte, read_image_file
from clfx.job import Job, frame_inputs
from clfx.sequence import has_frame_token
from clfx.settings import GraphicsSettings, flag_specs
from clfx.tune.schema import flat_settings

log = logging.getLogger(__name__)


def tune_dependencies():
    """(starlette, uvicorn), or a one-line UsageError that names the extra."""
    try:
        import starlette  # noqa: F401
        import uvicorn
    except ImportError:
        raise UsageError("clfx tune needs its web stack: pip install 'clfx[tune]'") from None
    return starlette, uvicorn


# ---------------------------------------------------------------------------------------------------
# settings <-> JSON
# ---------------------------------------------------------------------------------------------------

def flag_command(base: list[str], s: GraphicsSettings) -> list[str]:
    """``base`` plus one flag per setting that differs from the defaults (``--set name=value`` where a
    setting has no flag of its own)."""
    flags = {dotted: (flag, f) for dotted, flag, f in flag_specs()}
    now, default = flat_settings(s), flat_settings(GraphicsSettings())
    out = list(base)
    for dotted, v in now.items():
        if v == default[dotted]:
            continue
        flag, f = flags[dotted]
        if isinstance(v, bool):
            out.append(f"--{flag}" if v else f"--no-{flag}")
        elif v is None or isinstance(v, list) or f.metadata.get("kind") == "custom":
            out.append(f"--set={dotted}={json.dumps(v)}" if v is not None else f"--set={dotted}=")
        else:
            out += [f"--{flag}", str(v)]
    return [shlex.quote(x) for x in out]


# ---------------------------------------------------------------------------------------------------
# the session: one frame, one device, latest-wins rendering
# ---------------------------------------------------------------------------------------------------

def tune_frame(config, inputs: list[str], frame: int):
    """The G-buffer of the frame ``clfx tune`` works on: (graph inputs, camera, the input specs of that frame),
    decoded by the job a ``clfx process`` run of that frame would build (so the page's image is the run's)."""
    frames = [frame] if any(has_frame_token(s) for s in inputs) else None
    never_written = str(Path(tempfile.gettempdir()) / "clfx-tune-frame.png")  # the job's output is not written
    job = Job.from_config(config, list(inputs), never_written, frames=frames, frame=frame)
    try:
        data, cam, _ms = BatchRunner(job).decode(frame)
    except FileNotFoundError as exc:
        raise InputError(f"{exc.args[0]}: no such file (missing input)") from None
    return data.graph_inputs(), cam, frame_inputs(job, frame)


def tune_crypto(specs: list[str], layer: str | None = None):
    """(CryptoLayer, ranks) of the first Cryptomatte layer (or ``layer``) of a frame's files, for picking objects
    on the page; None when the files have none (or it cannot be decoded: a warning says why)."""
    files = [read_image_file(parse_input_spec(spec)[1]) for spec in specs]
    if not any(str(k).lower().startswith("cryptomatte/") for f in files for k in f.attrs):
        return None
    try:
        found, ranks, _f = read_cryptomatte(files, layer, "clfx tune")
    except CryptomatteError as exc:
        log.warning("%s; objects cannot be picked on the page", exc)
        return None
    return found, ranks


def tune_command(io, frame: int, specs: list[str] | None, size: tuple[int, int] | None = None) -> list[str]:
    """The command the page's settings extend (``flag_command``): ``clfx demo`` of that size, or ``clfx process``
    of the frame's inputs with the camera and preset of ``io``."""
    if specs is None:
        w, h = size or (1280, 720)
        return ["clfx", "demo", "--size", f"{w}x{h}", "--frame", str(frame), "-o", "demo.png"]
    command = ["clfx", "process", *specs, "-o", "out.png", "--frame", str(frame)]
    command += ["--camera", io.camera] if io.camera else (["--fov", f"{io.fov:g}"] if io.fov is not None else [])
    return command + (["--preset", io.preset] if io.preset else [])
