"""The code blocks of the README and of docs/*.md: the Python API blocks run (on the Blender test frame, on the
test device), the custom-pass blocks are the code of examples/custom_pass.py (which tests/test_graph.py runs),
the main job, the sequence and the cluster commands run as written, and every `clfx` command line of every
block names a real command and real flags of it."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tests.conftest import shared_file
from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
#: the README and the reference documentation, whose blocks are tested alike
DOCS = {"README.md": README, **{f"docs/{p.name}": p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))}}
ALL_TEXT = "\n".join(DOCS.values())


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", ALL_TEXT, re.S)


def _code(line: str) -> str:
    return line.split("  #")[0].strip()


def test_every_python_block_compiles():
    blocks = _python_blocks()
    assert len(blocks) >= 3
    for k, block in enumerate(blocks):
        compile(block, f"README.md python block {k}", "exec")


def test_custom_pass_blocks_are_the_tested_example():
    example = {_code(line) for line in (ROOT / "examples" / "custom_pass.py").read_text().splitlines()}
    shown = [b for b in _python_blocks() if "InvertPass" in b]
    assert len(shown) == 2
    for block in shown:
        for line in block.splitlines():
            if _code(line):
                assert _code(line) in example, f"README line not in examples/custom_pass.py: {line!r}"


def test_python_api_block_runs(runtime, tmp_path, monkeypatch):
    from clfx.device import Runtime

    block = next(b for b in _python_blocks() if "FrameProcessor(" in b)
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = shared_file("blender-small", "camera.json")
    monkeypatch.setattr(Runtime, "create", staticmethod(lambda *a: runtime))
    code = (block.replace('"cam.json"', repr(str(cam))).replace('"beauty.exr"', repr(str(exr)))
            .replace('"out.png"', repr(str(tmp_path / "out.png"))).replace('"out2.png"', repr(str(tmp_path / "out2.png"))))
    scope: dict = {}
    exec(compile(code, "README.md Python API", "exec"), scope)
    proc = scope["proc"]
    assert (proc.loads, proc.rebinds) == (1, 1)  # the second frame re-bound the plan
    import OpenImageIO as oiio

    a = oiio.ImageBuf(str(tmp_path / "out.png")).get_pixels(oiio.FLOAT)
    b = oiio.ImageBuf(str(tmp_path / "out2.png")).get_pixels(oiio.FLOAT)
    assert a.shape == (48, 64, 4) and not np.array_equal(a, b)


def _sh_blocks(text: str = ALL_TEXT) -> list[str]:
    return [b.replace("\\\n", " ") for b in re.findall(r"```sh\n(.*?)```", text, re.S)]


def test_sequence_example_runs_as_written(runtime, tmp_path):
    """The README's sequence commands, in a fresh folder (24 frames cut to 2 and 640x360 to 64x36 for time):
    the output folder is created, and nothing outside the working folder is written (docs/ stays as it is)."""
    import os
    import shlex
    import subprocess
    import sys

    make = re.search(r"`(python tools/make_demo_sequence.py [^`]*)`", ALL_TEXT).group(1)
    block = next(b for b in _sh_blocks() if "clfx process seq/demo.%04d.exr" in b)
    cmd = shlex.split(block.strip())
    assert cmd[0] == "clfx" and "--contact-sheet" in cmd
    cmd[cmd.index("--frames") + 1] = "1-2"
    env = dict(os.environ, CLFX_DEVICE=runtime.info.selector, PYTHONPATH=pythonpath(ROOT))
    mk = shlex.split(make)
    mk[1] = str(ROOT / mk[1])
    mk[mk.index("--frames") + 1] = "2"
    r = subprocess.run([sys.executable, *mk[1:], "--size", "64x36"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    docs_before = sorted((ROOT / "docs").rglob("*"))
    r = subprocess.run([sys.executable, "-m", "clfx.cli", *cmd[1:]], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert out == ["contact_sheet.png", "demo.0001.aovs.exr", "demo.0001.png", "demo.0002.aovs.exr", "demo.0002.png"]
    assert len(r.stdout.splitlines()) == 2  # --json: one line a frame
    assert sorted((ROOT / "docs").rglob("*")) == docs_before


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", ALL_TEXT, re.S)


def test_command_synopsis_names_real_commands_and_flags():
    """The Command line synopsis: each line's command exists and each --flag it shows is in that command's help."""
    from click.testing import CliRunner

    from clfx.cli import cli

    (synopsis,) = [b for b in _blocks("text") if b.startswith("clfx demo [")]
    runner = CliRunner()
    for line in synopsis.splitlines():
        line = line.split("#")[0]
        words = line.split()
        assert words[0] == "clfx", line
        r = runner.invoke(cli, [words[1], "--help"])
        assert r.exit_code == 0, (line, r.output)
        for flag in re.findall(r"(--[a-z][a-z0-9-]*)", line):
            assert flag in r.output, f"{flag} (README: {line.strip()!r}) is not an option of clfx {words[1]}"


def test_custom_effect_block_is_the_example_file():
    (block,) = _blocks("c")
    source = (ROOT / "examples" / "effects" / "swirl.cl").read_text()
    for line in block.splitlines():
        code = re.split(r"\s{2,}\(", line)[0].rstrip()
        if code.startswith("//"):
            assert code in source, code
        else:
            assert code.split(" {")[0] in source, code


def test_fresh_machine_demo_command_runs(runtime, tmp_path):
    """The main job as the README gives it (after the install): `clfx demo -o demo.png`, in a fresh folder."""
    import os
    import shlex
    import subprocess
    import sys

    first = _sh_blocks(README)[0]
    cmd = shlex.split(first.split("&&")[-1])
    assert cmd[:2] == ["clfx", "demo"]
    env = dict(os.environ, CLFX_DEVICE=runtime.info.selector, PYTHONPATH=pythonpath(ROOT))
    r = subprocess.run([sys.executable, "-m", "clfx.cli", *cmd[1:]], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "demo.png").stat().st_size > 10000
    # the README's picture is what that command renders today (tools/docs_pictures.sh regenerates it): devices
    # differ by a code value at most where the kernels agree, and a kernel change shows as tens of levels
    import OpenImageIO as oiio

    now = oiio.ImageBuf(str(tmp_path / "demo.png")).get_pixels(oiio.UINT8).astype(np.int16)
    committed = oiio.ImageBuf(str(ROOT / "docs" / "demo.png")).get_pixels(oiio.UINT8).astype(np.int16)
    assert now.shape == committed.shape
    off = np.abs(now - committed)
    assert (off > 2).mean() < 1e-3 and off.max() <= 8, (
        f"docs/demo.png is out of date ({(off > 2).mean():.2%} of values off by more than 2, at most {off.max()}): "
        "run tools/docs_pictures.sh")


def test_cluster_block_runs_and_dask_commands_have_those_flags(runtime, tmp_path):
    """The Clusters section: its local-cluster command runs (2 frames, 2 workers, tiny frames), and each
    `dask scheduler` / `dask worker` line uses flags those commands have."""
    import os
    import shlex
    import subprocess
    import sys

    import pytest

    pytest.importorskip("distributed")
    block = next(b for b in _sh_blocks() if "--cluster local:" in b)
    line = next(ln for ln in block.splitlines() if "--cluster local:" in ln).split("  #")[0]
    cmd = shlex.split(line)
    cmd[cmd.index("--frames") + 1] = "1-2"
    cmd[cmd.index("--cluster") + 1] = "local:2"
    mk = [sys.executable, str(ROOT / "tools" / "make_demo_sequence.py"), "seq", "--frames", "2", "--size", "64x36"]
    env = dict(os.environ, CLFX_DEVICE=runtime.info.selector, PYTHONPATH=pythonpath(ROOT))
    assert subprocess.run(mk, cwd=tmp_path, env=env, capture_output=True, timeout=300).returncode == 0
    for k in (1, 2):
        os.rename(tmp_path / "seq" / f"demo.{k:04d}.exr", tmp_path / f"shot.{k:04d}.exr")
    r = subprocess.run([sys.executable, "-m", "clfx.cli", *cmd[1:], "--fov", "50"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["shot.0001.exr", "shot.0002.exr"]
    hosts = next(b for b in _blocks("text") if "dask scheduler" in b)
    helps = {}
    for ln in hosts.splitlines():
        words = shlex.split(ln.split("$", 1)[1].split("  #")[0])
        words = [w for w in words if "=" not in w or w.startswith("--")]  # drop VAR=value prefixes
        sub = words[1]
        if sub not in helps:
            helps[sub] = subprocess.run([sys.executable, "-m", "distributed.cli.dask_" + sub, "--help"],
                                        capture_output=True, text=True, timeout=120).stdout
        for flag in (w for w in words if w.startswith("--")):
            assert flag in helps[sub], f"dask {sub} has no {flag}"


def test_job_block_runs_a_sequence(runtime, tmp_path, monkeypatch):
    """The README's sequence through Job and BatchRunner, without the CLI: three copies of the Blender test frame
    as shot.0001-0003.exr, its camera as cam.json, in a fresh working folder."""
    import shutil

    from clfx.device import Runtime

    block = next(b for b in _python_blocks() if "Job.from_config(" in b)
    for f in (1, 2, 3):
        shutil.copy(shared_file("blender-small", "gbuffer_64x48.exr"), tmp_path / f"shot.{f:04d}.exr")
    shutil.copy(shared_file("blender-small", "camera.json"), tmp_path / "cam.json")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CLFX_CONFIG_HOME", str(tmp_path / "no-user-config"))
    monkeypatch.setattr(Runtime, "create", staticmethod(lambda *a, **k: runtime))
    scope: dict = {}
    exec(compile(block, "README.md Job block", "exec"), scope)
    report = scope["report"]
    assert report.count("ok") == 3 and report.exit_code == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["shot.0001.png", "shot.0002.png", "shot.0003.png"]


def _clfx_lines() -> list[tuple[str, str]]:
    """(document, command line) of every `clfx ...` line in the sh and text blocks of the README and docs/."""
    out = []
    for name, text in DOCS.items():
        for block in re.findall(r"```(?:sh|text)\n(.*?)```", text, re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split("  #")[0].strip()
                if "&&" in line:
                    line = line.split("&&")[-1].strip()
                if line.startswith("clfx "):
                    out.append((name, line))
    return out


def test_every_clfx_command_line_in_the_docs_is_real():
    """Each `clfx` line of every block: the command exists and each --flag is one of its options (those after
    `--` of `clfx farm` are clfx process options)."""
    from click.testing import CliRunner

    from clfx.cli import cli

    lines = _clfx_lines()
    assert len(lines) > 20
    runner, helps = CliRunner(), {}
    for doc, line in lines:
        words = line.split()
        groups = [(words[1], words[2:])]
        if words[1] == "farm" and "--" in words:
            k = words.index("--")
            groups = [("farm", words[2:k]), ("process", words[k + 1:])]
        for command, rest in groups:
            if command not in helps:
                r = runner.invoke(cli, [command, "--help"], terminal_width=200)
                assert r.exit_code == 0, f"{doc}: clfx {command}: {r.output}"
                helps[command] = r.output
            for flag in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", " ".join(rest)):
                assert flag in helps[command], f"{doc}: {flag} is not an option of clfx {command} ({line!r})"


def test_readme_is_a_short_guide_with_contents():
    lines = README.splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines"
    assert any(line.startswith("Contents:") for line in lines[:15])
    for anchor in re.findall(r"\(#([a-z-]+)\)", README):
        assert any(h.lstrip("#").strip().lower().replace(" ", "-") == anchor for h in lines if h.startswith("## ")), anchor
    for doc in re.findall(r"\bdocs/[a-z_]+\.md\b", README):
        assert (ROOT / doc).is_file(), doc


def test_configuration_doc_lists_every_option():
    """docs/configuration.md has a row for every [io] and [cluster] option, with its default."""
    import dataclasses

    from clfx.config import ClusterOptions, IoOptions

    doc = DOCS["docs/configuration.md"]
    for cls in (IoOptions, ClusterOptions):
        defaults = cls()
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` | {getattr(defaults, f.name)!r} |" in doc, f.name


def test_nothing_cites_files_outside_the_repository():
    """Comments and docs cite docs/..., never the design notes this project started from (guide/*.md, "the
    seed") nor a folder beside the repository."""
    pattern = re.compile(r"guide/|\bthe seed\b|seed's|(?<![\w/])(?:passes|bench|style|files)\.md\b")
    offenders = []
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for folder in ("clfx", "tools", "tests", "examples"):
        files += [p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".cl", ".h", ".md", ".sh")]
    for p in files:
        for k, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line) and p.name != "test_readme.py":
                offenders.append(f"{p.relative_to(ROOT)}:{k}: {line.strip()[:100]}")
            if "../shared" in line and p.parts[len(ROOT.parts)] in ("clfx", "docs", "README.md"):
                offenders.append(f"{p.relative_to(ROOT)}:{k}: {line.strip()[:100]}")
    assert not offenders, "\n".join(offenders)
