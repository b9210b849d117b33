"""Jobs for render-farm managers, from the same arguments a local ``clfx process`` takes: an Open Job Description
bundle (AWS Deadline Cloud; ``openjd run`` runs it as a worker would) and an OpenCue outline (PyOutline).

A job has up to two steps: ``Analyze`` meters the whole shot once (``clfx analyze``, only when the run needs a
shot analysis: auto-exposure or temporal accumulation, and none was given), then ``Render`` runs the frame
range in chunks, each ``clfx process --frames CHUNK --shot-analysis ... --skip-existing``, after it. The
configuration is a ``clfx.toml`` beside the job, not inlined into the command lines; the device is left to the
worker's environment (``CLFX_DEVICE``). docs/farm.md says how to submit each.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from clfx.config import IoOptions
from clfx.config.toml import config_toml
from clfx.errors import InputError, SettingsError, shown
from clfx.files import write_file_atomically
from clfx.sequence import frame_set_text, has_frame_token, parse_frames, pattern
from clfx.shot import analysis_path, output_stem

#: the export formats of ``clfx farm --format`` (json: the task list)
FARM_FORMATS = ("json", "openjd", "opencue")
#: the [io] options a worker's environment decides, never written into a job's configuration
WORKER_OPTIONS = ("device", "devices", "streams", "max_memory")


@dataclass
class FarmJob:
    """What a farm job runs: the inputs as (role or None, absolute path), the output pattern, the frames, the
    chunk size, the configuration's text, the camera pattern for the analysis, whether an analysis step is
    needed (and the analysis file either way)."""

    name: str
    inputs: list[tuple[str | None, str]]
    output: str
    frames: list[int]
    chunk_size: int
    config_text: str
    camera: str | None
    analyze: bool
    analysis: str | None

    @property
    def frames_text(self) -> str:
        return frame_set_text(self.frames)

    @property
    def input_dir(self) -> str:
        """The folder that holds every input (their common parent)."""
        return os.path.commonpath([str(Path(p).parent) for _role, p in self.inputs])

    @property
    def output_dir(self) -> str:
        return str(Path(self.output).parent)


def _absolute(path: str) -> str:
    return str(Path(path).expanduser().absolute())


def farm_job(params: dict, cfg, chunk_size: int | None) -> FarmJob:
    """The job of ``clfx process`` ``params`` (click's parsed arguments) under the merged configuration ``cfg``,
    checked before anything is written: the output has a frame token, every input has every frame, and the run
    is one a chunk can do (no contact sheet, no cluster, no --chunk)."""
    # (here: clfx.io's spec parser comes with OpenImageIO, which loads when the command runs, not for --help)
    from clfx.io import parse_input_spec

    frames = parse_frames(params["frames_spec"])
    output = params["output"]
    if not has_frame_token(output):
        raise SettingsError(f"-o {shown(output)}: a farm job's output needs a frame token (e.g. out.%04d.exr), so that every "
                            f"task writes its own frames")
    if params.get("contact_sheet"):
        raise SettingsError("--contact-sheet is made from a whole run; a farm job's chunks cannot make it")
    inputs = []
    for spec in params["inputs"]:
        role, path = parse_input_spec(spec)
        if has_frame_token(path):
            pat = pattern(path, cfg.io.hash_style)  # what # means, as the run reads it
            missing = [f for f in frames if not Path(pat.path(f)).exists()]
            if missing:
                raise InputError(f"{shown(path)}: the input has no frame {missing[0]} ({shown(pat.path(missing[0]))})"
                                 + (f" and {len(missing) - 1} more" if len(missing) > 1 else "")
                                 + f"; the job's frames are {frame_set_text(frames)}")
        elif not Path(path).exists():
            raise InputError(f"{shown(path)}: no such file")
        inputs.append((role, _absolute(path)))
    s = cfg.settings
    needs = s.auto_exposure.enabled or s.temporal.enabled
    given = s.auto_exposure.shot_analysis
    if given and not Path(given).exists():
        raise InputError(f"--shot-analysis {shown(given)}: no such file")
    io = cfg.io
    camera = _absolute(io.camera) if io.camera else None
    defaults = IoOptions()
    job_io = dataclasses.replace(io, camera=camera, environment=_absolute(io.environment) if io.environment else None,
                                 skip_existing=True, **{k: getattr(defaults, k) for k in WORKER_OPTIONS})
    settings = s.copy()  # the job's own: its file paths made absolute, its analysis named by the command line
    for dotted in ("color_grading.lut_file", "lens.stmap"):
        group, name = dotted.split(".")
        value = getattr(getattr(settings, group), name)
        if value:
            setattr(getattr(settings, group), name, _absolute(value))
    cm = settings.color_management
    if cm.config and not str(cm.config).startswith("ocio://"):
        cm.config = _absolute(cm.config)
    analysis = _absolute(given) if given else (str(analysis_path(_absolute(output))) if needs else None)
    settings.auto_exposure.shot_analysis = None  # the command line names it: the step's own file
    size = chunk_size or 10
    return FarmJob(name=f"clfx {output_stem(output)}", inputs=inputs, output=_absolute(output), frames=frames, chunk_size=size,
                   config_text=config_toml(settings, job_io, only_changes=True), camera=camera,
                   analyze=bool(needs and not given), analysis=analysis)


def _same(path: str) -> str:
    return path


def analyze_args(job: FarmJob, config: str, frames: str | None = None, path=_same) -> list[str]:
    """``clfx analyze``'s arguments for the shot, over ``frames`` (default: the job's), each file's path through
    ``path``: it meters the first input that holds the colour (one without a role, or ``color=``)."""
    colour = next((p for role, p in job.inputs if role in (None, "color")), job.inputs[0][1])
    args = ["analyze", path(colour), "-o", path(job.analysis), "--frames", frames or job.frames_text, "--config",
            config]
    return args + (["--camera", path(job.camera)] if job.camera else [])


def render_args(job: FarmJob, config: str, frames: str, path=_same) -> list[str]:
    """``clfx process``'s arguments for one chunk ``frames``, each file's path through ``path``."""
    specs = [path(p) if role is None else f"{role}={path(p)}" for role, p in job.inputs]
    args = ["process", *specs, "-o", path(job.output), "--config", config, "--frames", frames, "--skip-existing"]
    return args + (["--shot-analysis", path(job.analysis)] if job.analysis else [])


# ---------------------------------------------------------------------------------------------- OpenJD
def openjd_template(job: FarmJob, folder: Path) -> dict:
    """The job template (schema jobtemplate-2023-09 with the TASK_CHUNKING extension) of a bundle in ``folder``:
    job parameters for the frames, the chunk size, the bundle folder (clfx.toml; by default the template's), the
    input and output folders (no defaults: the schema allows none outside the bundle; the parameter files give
    them) and the clfx command; an Analyze step when the job needs one and a Render step over chunks of the
    frames that depends on it."""
    cfg = "{{Param.JobDir}}/clfx.toml"
    in_dir, out_dir = job.input_dir, job.output_dir

    def mapped(path: str) -> str:  # a path under the input or output folder, through its job parameter
        p = str(path)
        for root, param in ((out_dir, "OutputDir"), (in_dir, "InputDir")):
            if p == root or p.startswith(root + os.sep):
                return "{{Param.%s}}" % param + p[len(root):]
        return p

    def action(args: list[str]) -> dict:
        return {"actions": {"onRun": {"command": "{{Param.Clfx}}", "args": args,
                                      "timeout": 86400, "cancelation": {"mode": "NOTIFY_THEN_TERMINATE"}}}}

    params = [
        {"name": "Frames", "type": "STRING", "default": job.frames_text, "description": "the frames to render"},
        {"name": "ChunkSize", "type": "INT", "default": job.chunk_size, "minValue": 1,
         "description": "frames a task renders (each task opens its device and binds its plan once)"},
        {"name": "JobDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "IN", "default": ".",
         "description": "this bundle's folder, which holds clfx.toml"},
        {"name": "InputDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "IN",
         "description": "the G-buffer folder"},
        {"name": "OutputDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "OUT",
         "description": "where the frames (and the shot analysis) go"},
        {"name": "Clfx", "type": "STRING", "default": "clfx",
         "description": "the clfx command on the workers (a path, if it is not on their PATH)"},
    ]
    render = {"name": "Render",
              "parameterSpace": {"taskParameterDefinitions": [
                  {"name": "Frame", "type": "CHUNK[INT]", "range": "{{Param.Frames}}",
                   "chunks": {"defaultTaskCount": "{{Param.ChunkSize}}", "rangeConstraint": "CONTIGUOUS"}}]},
              "script": action(render_args(job, cfg, "{{Task.Param.Frame}}", mapped))}
    steps = []
    if job.analyze:
        steps.append({"name": "Analyze", "script": action(analyze_args(job, cfg, "{{Param.Frames}}", mapped))})
        render["dependencies"] = [{"dependsOn": "Analyze"}]
    steps.append(render)
    return {"specificationVersion": "jobtemplate-2023-09", "extensions": ["TASK_CHUNKING"], "name": job.name,
            "parameterDefinitions": params, "steps": steps}


def check_openjd(template: dict) -> None:
    """The template through openjd-model's own parser (clfx[farm]); a SettingsError naming what it refuses."""
    # (here: openjd-model is the optional clfx[farm] extra)
    from openjd.model import DocumentType, decode_job_template, document_string_to_object

    try:
        decode_job_template(template=document_string_to_object(document=json.dumps(template),
                                                               document_type=DocumentType.JSON),
                            supported_extensions=["TASK_CHUNKING"])
    except Exception as exc:  # openjd-model's DecodeValidationError: the schema's own words
        raise SettingsError(f"the OpenJD template does not validate: {exc}") from None


def write_openjd_bundle(job: FarmJob, folder: str | Path) -> Path:
    """A job bundle folder: template.yaml (JSON, which is YAML), Deadline Cloud's parameter_values.yaml and
    asset_references.yaml, job_parameters.json (the same values for ``openjd run -p file://...``) and the job's
    clfx.toml; each file written whole or not at all. Returns the folder."""
    folder = Path(folder).absolute()
    template = openjd_template(job, folder)
    check_openjd(template)
    folder.mkdir(parents=True, exist_ok=True)
    # Deadline Cloud's bundle files: the parameter values a submission starts from, and the folders it reads
    # and writes (its job attachments)
    given = {"Frames": job.frames_text, "ChunkSize": job.chunk_size, "InputDir": job.input_dir,
             "OutputDir": job.output_dir, "JobDir": str(folder)}
    values = {"parameterValues": [{"name": k, "value": v} for k, v in given.items()]}
    assets = {"assetReferences": {"inputs": {"directories": [job.input_dir], "filenames": [str(folder / "clfx.toml")]},
                                  "outputs": {"directories": [job.output_dir]}}}
    for name, text in (("clfx.toml", job.config_text), ("template.yaml", json.dumps(template, indent=2) + "\n"),
                       ("parameter_values.yaml", json.dumps(values, indent=2) + "\n"),
                       ("job_parameters.json", json.dumps(given, indent=2) + "\n"),
                       ("asset_references.yaml", json.dumps(assets, indent=2) + "\n")):
        write_file_atomically(folder / name, text.encode())
    return folder


# ---------------------------------------------------------------------------------------------- OpenCue
def opencue_outline(job: FarmJob, config: str, show: str, shot: str, user: str):
    """A PyOutline outline (clfx[farm]'s opencue-pyoutline): an ``analyze`` Shell layer (when the job needs one)
    and a ``render`` Shell layer over the frames in chunks of ``chunk_size``, which depends on it; OpenCue gives
    each chunk's first and last frame as #FRAME_START# and #FRAME_END#."""
    logging.getLogger("outline").setLevel(logging.WARNING)  # its INFO lines of loading its config and backend
    # (here: PyOutline is the optional clfx[farm] extra)
    import outline
    import outline.modules.shell

    ol = outline.Outline(job.name.replace(" ", "_"), shot=shot, show=show, user=user)
    frames = f"{job.frames[0]}-{job.frames[-1]}"
    render = outline.modules.shell.Shell(
        "render", command=["clfx", *render_args(job, config, "#FRAME_START#-#FRAME_END#")], range=frames,
        chunk=job.chunk_size, threads=1)
    if job.analyze:
        analyze = outline.modules.shell.Shell("analyze", command=["clfx", *analyze_args(job, config)],
                                              range=str(job.frames[0]), chunk=1, threads=1)
        ol.add_layer(analyze)
        render.depend_all(analyze)  # layer on layer: every chunk waits for the whole analysis
    ol.add_layer(render)
    return ol


def opencue_spec(ol) -> str:
    """The job specification XML PyOutline submits to Cuebot (its serialiser, commands run directly)."""
    # (here: PyOutline is the optional clfx[farm] extra)
    import outline.cuerun

    return outline.cuerun.OutlineLauncher(ol).serialize(use_pycuerun=False)
