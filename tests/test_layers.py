"""The architecture, enforced: only clfx/device imports pyopencl, imports go one way
(cli -> batch -> pipeline -> passes/configure -> graph/plan; pipeline -> device), and planning - with its
CLI commands and its tests - works with pyopencl unimportable."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "clfx"

#: layer of each module (by path under clfx/); everything else is "base" (errors, images, settings, io, ...)
LAYERS = {"graph.py": "graph", "plan.py": "plan", "pipeline.py": "pipeline", "batch.py": "batch", "cluster.py": "cluster",
          "tune.py": "tune", "cli.py": "cli"}
#: what each layer may import (besides itself and the standard library / third-party packages)
ALLOWED = {
    "base": {"base"},
    "graph": {"base", "plan"},  # RenderGraph.plan() hands the graph to the planner
    "plan": {"base", "graph"},
    "passes": {"base", "graph", "plan"},
    "device": {"base", "graph", "plan"},
    "pipeline": {"base", "graph", "plan", "passes", "device"},
    "batch": {"base", "pipeline"},
    "cluster": {"base", "batch", "device"},  # a worker runs the batch runner on its chunk, on one of its GPUs
    "tune": {"base", "graph", "passes", "pipeline"},  # a FrameProcessor and the demo's depth
    "cli": {"base", "graph", "plan", "passes", "device", "pipeline", "batch", "cluster", "tune"},
}


def _layer_of_module(mod: str) -> str | None:
    """The layer of an imported ``clfx...`` module name (None for the package itself)."""
    parts = mod.split(".")
    if parts[0] != "clfx":
        return None
    if len(parts) == 1:
        return "base"  # clfx/__init__: version and error/settings names
    if parts[1] in ("passes", "device"):
        return parts[1]
    return LAYERS.get(parts[1] + ".py", "base")


def _layer_of_file(path: Path) -> str:
    rel = path.relative_to(PKG)
    if rel.parts[0] in ("passes", "device"):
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
    env = dict(os.environ, PYTHONPATH=str(ROOT))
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
