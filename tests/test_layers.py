"""The architecture, enforced: only clfx/device imports pyopencl, imports go one way
(cli -> cluster -> batch -> job -> pipeline -> passes/configure -> graph/plan; pipeline -> device), the CLI
calls only what a Python user can call, and planning - with its CLI commands and its tests - works with pyopencl
unimportable."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "clfx"

#: layer of each module (by path under clfx/); everything else is "base" (errors, images, settings, config, io, ...)
LAYERS = {"graph.py": "graph", "plan.py": "plan", "pipeline.py": "pipeline", "analysis.py": "pipeline", "batch.py": "batch",
          "cluster.py": "cluster",
          "tune.py": "tune", "job.py": "job", "metadata.py": "job", "opencl.py": "job"}
#: packages that are one layer each
PACKAGES = ("passes", "device", "cli")
#: what each layer may import (besides itself and the standard library / third-party packages)
ALLOWED = {
    "base": {"base"},
    "graph": {"base", "plan"},  # RenderGraph.plan() hands the graph to the planner
    "plan": {"base", "graph"},
    "passes": {"base", "graph", "plan"},
    "device": {"base", "graph", "plan"},
    "pipeline": {"base", "graph", "plan", "passes", "device"},
    # a run resolved from the configuration: channel options, camera, colour checks, metadata, device selectors
    "job": {"base", "plan", "passes", "device"},
    "batch": {"base", "pipeline", "job"},
    "cluster": {"base", "batch", "device", "job"},  # a worker runs the batch runner on its chunk, on one of its GPUs
    "tune": {"base", "graph", "passes", "pipeline", "job", "batch"},  # a FrameProcessor; the frame a job decodes
    "cli": {"base", "graph", "plan", "passes", "device", "pipeline", "job", "batch", "cluster", "tune"},
}


def _layer_of_module(mod: str) -> str | None:
    """The layer of an imported ``clfx...`` module name (None for the package itself)."""
    parts = mod.split(".")
    if parts[0] != "clfx":
        return None
    if len(parts) == 1:
        return "base"  # clfx/__init__: version and error/settings names
    if parts[1] in PACKAGES:
        return parts[1]
    return LAYERS.get(parts[1] + ".py", "base")


def _layer_of_file(path: Path) -> str:
    rel = path.relative_to(PKG)
    if rel.parts[0] in PACKAGES:
        return rel.parts[0]
    return LAYERS.get(rel.name, "base")


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module a file imports, at any depth (function-level imports included)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return out


def _package_files() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def test_only_the_device_package_imports_pyopencl():
    offenders = [f"{p.relative_to(ROOT)}:{line} imports {mod}" for p in _package_files()
                 for line, mod in _imports(p) if mod.split(".")[0] == "pyopencl" and _layer_of_file(p) != "device"]
    assert not offenders, "pyopencl outside clfx/device:\n" + "\n".join(offenders)
    # and the device package really is where it is used
    assert any(mod == "pyopencl" for p in (PKG / "device").glob("*.py") for _, mod in _imports(p))


def test_imports_go_one_way():
    offenders = []
    for p in _package_files():
        layer = _layer_of_file(p)
        for line, mod in _imports(p):
            target = _layer_of_module(mod)
            if target is None or target == layer:
                continue
            if target not in ALLOWED[layer]:
                offenders.append(f"{p.relative_to(ROOT)}:{line} ({layer}) imports {mod} ({target})")
    assert not offenders, "imports against the layer order:\n" + "\n".join(offenders)


def test_the_benchmark_harness_is_not_in_the_package():
    assert not (PKG / "bench.py").exists() and (ROOT / "tools" / "bench.py").exists()


_NO_OPENCL = "import sys; sys.modules['pyopencl'] = None; "


def _run_without_opencl(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    return subprocess.run([sys.executable, "-c", _NO_OPENCL + code], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=300)


@pytest.mark.parametrize("argv", [["graph"], ["graph", "--dot", "--ssao", "--bloom", "--size", "320x180"],
                                  ["settings"], ["settings", "--toml"]])
def test_planning_commands_run_without_opencl(argv):
    r = _run_without_opencl(f"from clfx.cli import main; main({argv!r})")
    assert r.returncode == 0, r.stderr
    assert "pyopencl" not in r.stderr
    if argv[:2] == ["graph", "--dot"]:
        assert r.stdout.startswith("digraph clfx {") and '"pass:SsaoPass"' in r.stdout
    elif argv == ["graph"]:
        assert "render graph: 1920x1080" in r.stdout and "PostProcessPass" in r.stdout


def test_planning_tests_run_without_opencl():
    r = _run_without_opencl("import pytest; sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', "
                            "'tests/test_plan.py', 'tests/test_settings.py']))")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert " passed" in r.stdout and "skipped" not in r.stdout.splitlines()[-1]


def test_device_use_without_opencl_is_a_clear_error():
    r = _run_without_opencl("from clfx.cli import main; main(['demo', '-o', '/tmp/never-written.png'])")
    assert r.returncode == 4 and "OpenCL is not available" in r.stderr and "clfx[pocl]" in r.stderr
    assert "Traceback" not in r.stderr


def _cli_imports() -> list[tuple[Path, int, str, str]]:
    """(file, line, module, name) of every ``from clfx... import name`` in clfx/cli (any depth)."""
    out = []
    for p in sorted((PKG / "cli").glob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("clfx") and node.level == 0:
                out += [(p, node.lineno, node.module, a.name) for a in node.names]
    return out


def test_the_cli_calls_only_what_a_python_user_can():
    """clfx/cli parses and calls the library: every name it imports from outside clfx/cli is public (no leading
    underscore, in no private module), so a Python user can build any run the CLI builds."""
    imports = [(p, line, mod, name) for p, line, mod, name in _cli_imports() if not mod.startswith("clfx.cli")]
    assert imports, "the CLI imports nothing from the library?"
    private = [f"{p.relative_to(ROOT)}:{line} imports {name} from {mod}" for p, line, mod, name in imports
               if (name.startswith("_") and not name.startswith("__")) or any(part.startswith("_") for part in
                                                                                   mod.split("."))]
    assert not private, "the CLI reaches private names:\n" + "\n".join(private)
    # and nothing reaches into a module's private attributes either (clfx.x._y)
    for p in (PKG / "cli").glob("*.py"):
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                base = node.value
                assert not (isinstance(base, ast.Name) and base.id in {"clfx", "config", "job", "cluster"}), \
                    f"{p.relative_to(ROOT)}:{node.lineno} reads the private {node.attr}"


def test_private_names_stay_in_their_module():
    """A name with a leading underscore is used only in the module that defines it (what is shared is public)."""
    offenders = []
    for p in _package_files():
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("clfx"):
                offenders += [f"{p.relative_to(ROOT)}:{node.lineno} imports {a.name} from {node.module}"
                              for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    assert not offenders, "\n".join(offenders)


def test_cli_modules_are_short():
    """The CLI is parsing: each module at most 300 lines, no function (command included) over 60; likewise
    no function over 60 lines in the configuration, the job and the batch runner."""
    long = []
    files = sorted((PKG / "cli").glob("*.py")) + [PKG / "config.py", PKG / "job.py", PKG / "batch.py"]
    for p in files:
        src = p.read_text()
        if p.parent.name == "cli" and len(src.splitlines()) > 300:
            long.append(f"{p.relative_to(ROOT)}: {len(src.splitlines())} lines")
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not long, "\n".join(long)
