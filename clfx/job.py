"""A run of the frame processor, resolved once: :class:`Job` says what to read, what to write and how.

``Job.from_config(config, inputs, output)`` turns a merged :class:`~clfx.config.Config` (defaults, files,
``CLFX_*``, the command line) into a job: the channel options of the renderer preset, the camera, the input
colour space, the output metadata and every check that can fail before a frame is read. ``clfx process``,
``clfx tune`` and a Python user build their runs through it; :class:`clfx.batch.BatchRunner` or the cluster
(clfx.cluster) run it.
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from clfx.camera import Camera
from clfx.color import space_from_metadata
from clfx.config import Config, IoOptions
from clfx.errors import ClfxError, InputError, SettingsError, UsageError, did_you_mean
from clfx.files import check_not_inputs, remove_stale_temporaries
from clfx.gbuffer import RESOURCES, role_of
from clfx.io import ReadRequest, check_output_path, check_roles, header_attributes, parse_input_spec, read_environment
from clfx.limits import DEFAULT_MAX_PIXELS, ReadLimits
from clfx.metadata import check_color, output_metadata
from clfx.opencl import device_module
from clfx.passes.configure import camera_needed, chain_resources, required_inputs
from clfx.presets import get_preset
from clfx.sequence import Pattern, has_frame_token, pattern
from clfx.settings import GraphicsSettings, flag_specs

log = logging.getLogger(__name__)
#: the [io] defaults, which a Job built field by field starts from (defined once, in IoOptions)
_IO = IoOptions()


@dataclass
class Job:
    """Everything a run needs, resolved: build it with :meth:`from_config` (or field by field)."""

    inputs: list[str]  # role-tagged specs; paths may hold a frame token
    output: str  # path or pattern
    frames: list[int] | None  # None: a single frame (no tokens)
    settings: GraphicsSettings
    bits: Any = None
    read_request: ReadRequest = field(default_factory=ReadRequest)  # what read_frame reads (channels, spaces...)
    camera: Camera | None = None  # one camera for the shot
    camera_pattern: str | None = None  # a JSON sidecar per frame (cam_%04d.json)
    camera_builder: Callable[[int, int], Camera] | None = None  # e.g. --fov, built at the frame size
    environment: np.ndarray | None = None  # a lat-long map SSR falls back to (--environment), the same every frame
    aovs: tuple[str, ...] = ()
    aov_mode: str = _IO.aov_files  # layers: one <out>.aovs.exr; separate: <out>.<aov>.exr each
    contact_sheet: str | None = None
    skip_missing: bool = False
    skip_existing: bool = False
    keep_going: bool = False
    linear_output: bool = False
    keep_overscan: bool = False  # write an overscan read whole (ReadRequest.overscan) instead of its display window
    devices: tuple[str | None, ...] = (None,)
    streams: int | None = None  # contexts per device: None = 2 on GPUs (uploads overlap compute), 1 on CPUs
    io_threads: int = _IO.io_threads
    hash_style: str = _IO.hash_style
    single_frame_number: int = 0
    metadata: dict[str, str] = field(default_factory=dict)
    max_memory: int | None = None  # bytes per device context (--max-memory); None: the device's (and host's)
    #: the whole shot's frames when this job is a part of it (--chunk, a cluster's chunk): temporal
    #: accumulation processes the earlier frames a part's first frames average (None: ``frames`` is the shot)
    shot_frames: list[int] | None = None

    @property
    def read_options(self) -> dict[str, Any]:
        """The read request's fields by name (what a log or a test shows)."""
        return {f.name: getattr(self.read_request, f.name) for f in dataclasses.fields(self.read_request)}

    def frame_numbers(self) -> list[int]:
        """The frames of the run: ``frames``, or the single frame's number."""
        return self.frames if self.frames is not None else [self.single_frame_number]

    def pattern(self, text: str) -> Pattern | None:
        return pattern(text, self.hash_style) if has_frame_token(text) else None

    @classmethod
    def from_config(cls, config: Config, inputs: list[str], output: str, *, frames: list[int] | None = None,
                    frame: int = 0, contact_sheet: str | None = None) -> "Job":
        """The job of ``inputs`` (role-tagged specs, paths may hold a frame token) to ``output`` under ``config``:
        its [graphics] settings (copied: the config is not changed) and [io] options. Every usage error that does
        not need a frame's pixels is raised here (bit depth, output folder, frame tokens, outputs that are
        inputs, colour management, camera options); the input colour space a file declares is taken when the
        config names none."""
        io = config.io
        settings = copy.deepcopy(config.settings)
        if io.linear and Path(output).suffix.lower() != ".exr":
            raise SettingsError("--linear writes scene-linear values: the output must be .exr")

        bits = check_output_path(output, io.bits if io.bits is not None else ("half" if io.linear else None),
                                 create_folder=True)
        memory = None if io.max_memory is None else io.max_memory.parsed
        job = cls(inputs=list(inputs), output=output, frames=frames, settings=settings, bits=bits,
                  read_request=read_request(settings, io, read_limits(io, memory), config.origins),
                  aovs=tuple(io.aov),
                  aov_mode=io.aov_files, contact_sheet=contact_sheet, skip_missing=io.skip_missing,
                  skip_existing=io.skip_existing, keep_going=io.keep_going, linear_output=io.linear,
                  keep_overscan=io.keep_overscan,
                  devices=device_selectors(io), streams=io.streams, io_threads=io.io_threads,
                  hash_style=io.hash_style, single_frame_number=frame, max_memory=memory)
        check_aovs(settings, job.aovs)
        check_job(job, io.camera, io.environment)
        job.camera_pattern, job.camera_builder = camera_source(io)
        if not settings.color_management.input_colorspace:
            declared = declared_colorspace(job)  # the file's own declaration, else the working space
            if declared:
                settings.color_management.input_colorspace = declared
                log.info("input colour space %s (from the file's metadata)", declared)

        check_color(settings)
        job.metadata = output_metadata(settings, linear=io.linear)
        if io.environment:
            job.environment = read_environment(io.environment)
        if contact_sheet:
            check_output_path(contact_sheet, create_folder=True)
        return job


def read_limits(io: IoOptions, max_memory: int | None = None):
    """The :class:`~clfx.limits.ReadLimits` of a run: [io] max_pixels (``--max-pixels``) and the memory budget."""
    return ReadLimits(DEFAULT_MAX_PIXELS if io.max_pixels is None else io.max_pixels.parsed, max_memory)


def graph_inputs(settings: GraphicsSettings) -> tuple[str, ...]:
    """The graph inputs the configured chain reads: the colour, then what its passes require."""
    return tuple(dict.fromkeys(("scene_color", *required_inputs(settings))))


def required_roles(settings: GraphicsSettings) -> tuple[str, ...]:
    """The G-buffer roles the configured chain cannot run without (from its passes' Read declarations)."""
    return tuple(role_of(name) for name in required_inputs(settings))


def _switched(settings: GraphicsSettings, on: bool):
    """For each pass switch (a setting ``...enabled``) that is not ``on`` in ``settings``: (its dotted name, its
    flag, a copy of ``settings`` with it turned ``on``) - what the chain would be with that one switch flipped."""
    for dotted, flag, _f in flag_specs():
        if dotted.endswith("enabled") and settings.get_path(dotted) is (not on):
            trial = copy.deepcopy(settings)
            trial.set_path(dotted, on)
            yield dotted, flag, trial


def check_aovs(settings: GraphicsSettings, aovs: tuple[str, ...]) -> None:
    """UsageError, before any frame is read, for an ``--aov`` that is neither a G-buffer input nor written by the
    configured chain: the names that are, a did-you-mean, and the switch that would produce it."""
    if not aovs:
        return
    written = chain_resources(settings)
    have = tuple(dict.fromkeys((*RESOURCES, *written)))
    switched: dict[str, str] = {}  # what another pass would write -> the flag that turns that pass on
    for _dotted, flag, trial in _switched(settings, True):
        try:
            for name in chain_resources(trial):
                if name not in have:
                    switched.setdefault(name, flag)
        except ClfxError:
            continue
    for a in aovs:
        if a in have:
            continue
        if a in switched:
            hint = f"; --{switched[a]} turns on the pass that writes it"
        else:
            near = did_you_mean(a, [*have, *switched])
            name = near.split("'")[1] if near else ""
            hint = near + (f" (--{switched[name]} turns on the pass that writes it)" if name in switched else "")
        raise UsageError(f"--aov {a}: neither a G-buffer input nor written by this chain{hint}; G-buffer inputs: "
                         f"{', '.join(RESOURCES)}; this chain writes: {', '.join(written)}")


def role_reasons(settings: GraphicsSettings, origins: dict[str, str] | None = None) -> dict[str, str]:
    """For each G-buffer role the chain requires beyond colour, what asks for it: the switch that turns the pass
    on, the configuration layer that set it and the flag that turns it off (``SSAO (ssao_enabled = true from
    ./clfx.toml; --no-ssao turns it off)``), so that "no depth channel" says why a depth channel was wanted."""
    need = [r for r in required_roles(settings) if r != "color"]
    out: dict[str, str] = {}
    if not need:
        return out
    for dotted, flag, trial in _switched(settings, False):
        try:
            without = set(required_roles(trial))
        except ClfxError:
            continue
        for r in need:
            if r not in without and r not in out:
                where = (origins or {}).get(dotted, "the defaults")
                out[r] = f"{dotted} = true, set by {where}; --no-{flag} turns it off"
    return out


class _LazyReasons(Mapping):
    """:func:`role_reasons`, worked out only when a frame lacks a required role (it plans a trial chain for each
    pass switch): reading frames that have what the chain needs never pays for it."""

    def __init__(self, settings: GraphicsSettings, origins: dict[str, str] | None) -> None:
        self._args, self._reasons = (settings, origins), None

    def _get(self) -> dict[str, str]:
        if self._reasons is None:
            self._reasons = role_reasons(*self._args)
        return self._reasons

    def __getitem__(self, role: str) -> str:
        return self._get()[role]

    def __iter__(self):
        return iter(self._get())

    def __len__(self) -> int:
        return len(self._get())


def read_request(settings: GraphicsSettings, io: IoOptions, limits=None,
                 origins: dict[str, str] | None = None) -> ReadRequest:
    """The :class:`~clfx.io.ReadRequest` of a job: the channel names and conventions of ``io``, over its renderer
    preset's (``io.preset``, the generic one when unset)."""
    preset = get_preset(io.preset).with_overrides(color=io.color, depth=io.depth, normals=io.normals, mask=io.mask,
                                                  ids=io.ids, normals_space=io.normals_space,
                                                  depth_meaning=io.depth_meaning)

    return ReadRequest(color=preset.color, depth=preset.depth, normals=preset.normals, mask=preset.mask,
                       reflectivity=io.reflectivity, albedo=io.albedo, ids=preset.ids, motion=io.motion,
                       motion_convention=io.motion_convention, normals_space=preset.normals_space,
                       nonfinite=io.nonfinite, depth_meaning=preset.depth_meaning,
                       camera_from_header=preset.camera_from_header, require=required_roles(settings),
                       limits=limits, require_why=_LazyReasons(settings, origins),
                       camera_needed=camera_needed(settings) or preset.depth_meaning == "distance",
                       matte=settings.matte, matte_layer=settings.matte_layer, overscan=io.overscan)


def device_selectors(io: IoOptions) -> tuple[str | None, ...]:
    """The device contexts of a run: [io] devices (``all`` or selectors), else the one device (None: the default)."""
    if io.devices:
        return device_module().device_selectors(io.devices)
    return (io.device,)


def camera_source(io: IoOptions) -> tuple[str | None, Callable[[int, int], Camera] | None]:
    """(a per-frame camera pattern, or a builder called with the frame size) from [io] camera, fov or
    focal_length and sensor; (None, None) when none is given (a header may still hold one)."""
    if io.camera:
        if has_frame_token(io.camera):
            return io.camera, None
        return None, functools.partial(Camera.from_json, io.camera)  # picklable (clusters)
    if io.fov is not None:
        return None, functools.partial(Camera.from_fov, fov_y_deg=io.fov)
    if io.focal_length is not None:
        if io.sensor is None:
            raise SettingsError("--focal-length needs --sensor (mm, e.g. 36 or 36x24)")
        try:
            parts = [float(v) for v in io.sensor.lower().split("x")]
        except ValueError:
            raise SettingsError(f"--sensor must be a number or WxH in mm; got {io.sensor!r}") from None
        size = tuple(parts) if len(parts) == 2 else parts[0]
        return None, functools.partial(Camera.from_focal_length, focal_mm=io.focal_length, sensor_mm=size,
                                       fit=io.sensor_fit)
    return None, None


def declared_colorspace(job: Job) -> str | None:
    """The colour space the first readable colour input of ``job`` declares in its header (None: none)."""
    for f in job.frame_numbers()[:50]:
        paths = [p for r, p in map(parse_input_spec, frame_inputs(job, f)) if r in (None, "color", "colour")]
        if not paths or not Path(paths[0]).is_file():
            continue
        try:
            return space_from_metadata(header_attributes(paths[0]))
        except InputError:
            return None  # the reader reports an unreadable file with its own message
    return None


def frame_inputs(job: Job, frame: int) -> list[str]:
    """The input specs of one frame (frame tokens replaced)."""
    out = []
    for spec in job.inputs:
        role, path = parse_input_spec(spec)
        pat = job.pattern(path)
        p = pat.path(frame) if pat else path
        out.append(f"{role}={p}" if role else p)
    return out


def frame_output(job: Job, frame: int) -> str:
    pat = job.pattern(job.output)
    return pat.path(frame) if pat else job.output


def aov_paths(job: Job, output: str) -> dict[str, str]:
    """Where the AOVs of a frame go: {"*": layered exr} or {aov: file}."""
    base = Path(output)
    stem = base.with_suffix("")
    if job.aov_mode == "layers":
        return {"*": f"{stem}.aovs.exr"}
    return {a: f"{stem}.{a}.exr" for a in job.aovs}


def prepare_output_folders(job: Job) -> None:
    """Before a run writes: remove temporaries that stopped clfx runs left in its output folders (as the first
    frame, its AOV files and the contact sheet name them). Folders that do not exist yet are created by the first
    write into them (clfx.files.ensure_folder; check_output_path made sure they can be), so a run that fails
    at once leaves none behind."""
    frames = job.frame_numbers()
    out = frame_output(job, frames[0])
    paths = [out] + (list(aov_paths(job, out).values()) if job.aovs else []) + [job.contact_sheet or out]
    for folder in dict.fromkeys(Path(p).parent for p in paths):
        if folder.is_dir():
            remove_stale_temporaries(folder)


def check_job(job: Job, camera_path: str | None = None, environment: str | None = None) -> None:
    """Usage errors before any work: each role once, tokens in inputs/output agree with --frames, and no output
    (beauty, AOV file, contact sheet) is an input of any frame."""
    check_roles(job.inputs)
    _check_tokens(job)
    check_outputs_not_inputs(job, camera_path, environment)


def check_outputs_not_inputs(job: Job, camera_path: str | None = None, environment: str | None = None) -> None:
    """UsageError when any output of the run is one of its inputs (after links; hard links too), so that
    ``clfx process y.exr -o y.exr`` and in-place sequences are refused before anything is read."""
    frames = job.frame_numbers()
    seq = job.frames is not None
    inputs: list[tuple[str, str]] = []
    outputs: list[tuple[str, str]] = []
    for f in frames:
        tag = f" (frame {f})" if seq else ""
        inputs += [(f"input{tag}", parse_input_spec(spec)[1]) for spec in frame_inputs(job, f)]
        out = frame_output(job, f)
        outputs.append((f"output{tag}", out))
        if job.aovs:
            outputs += [(f"AOV file{tag}", path) for path in aov_paths(job, out).values()]
        cam = camera_path or job.camera_pattern
        if cam:
            pat = job.pattern(cam)
            inputs.append((f"camera file{tag}", pat.path(f) if pat else cam))
    if environment:
        inputs.append(("environment map", environment))
    if job.contact_sheet:
        outputs.append(("contact sheet", job.contact_sheet))
    check_not_inputs(outputs, inputs)


def _check_tokens(job: Job) -> None:
    tokens_in = [has_frame_token(parse_input_spec(s)[1]) for s in job.inputs]
    if job.frames is None:
        if any(tokens_in) or has_frame_token(job.output):
            raise UsageError("the inputs or output hold a frame token (%04d, ####): give --frames, e.g. 1001-1100")
        return
    if not has_frame_token(job.output) and len(job.frames) > 1:
        raise UsageError(f"{len(job.frames)} frames but the output {job.output!r} has no frame token: every frame "
                         f"would overwrite it; use e.g. out.%04d.png")
    if not any(tokens_in) and len(job.frames) > 1:
        raise UsageError("several frames but no input holds a frame token (%04d, ####)")


def open_runtime(io: IoOptions, writing: str | None = None):
    """The runtime of [io] ``device`` and ``max_memory`` (the one-image commands: demo, reference, graph, tune);
    with ``writing``, once the temporaries that stopped runs left in that output's folder are gone."""
    if writing is not None:
        remove_stale_temporaries(Path(writing).parent)
    memory = None if io.max_memory is None else io.max_memory.parsed
    return device_module().Runtime.create(io.device, memory)
