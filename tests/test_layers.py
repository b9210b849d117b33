"""The architecture, enforced: only clfx/device imports pyopencl, imports go one way
(cli -> cluster -> batch -> job -> pipeline -> passes/configure -> graph/plan; pipeline -> device; everything
-> config -> core), no module imports itself back through others (no circle but graph <-> plan), the CLI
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

#: layer of each module (by path under clfx/); everything else is "base" (images, io, camera, shot, ...)
LAYERS = {"graph.py": "graph", "plan.py": "plan", "pipeline.py": "pipeline", "analysis.py": "pipeline", "batch.py": "batch",
          "cluster.py": "cluster",
          "job.py": "job", "metadata.py": "job", "opencl.py": "job",
          # the configuration wing (clfx/config/; clfx/settings.py keeps its import path) and what it stands on
          "settings.py": "config",
          "errors.py": "core", "files.py": "core", "limits.py": "core", "gbuffer.py": "core", "color.py": "core",
          "custom_effects.py": "core", "camera.py": "core", "presets.py": "core", "sequence.py": "core",
          "cryptomatte.py": "core", "chunks.py": "core", "dask_client.py": "cluster", "farm.py": "job"}
#: packages that are one layer each
PACKAGES = ("passes", "device", "cli", "config", "io", "tune")
#: what each layer may import (besides itself and the standard library / third-party packages); every layer but
#: core may import config and core
ALLOWED = {
    "core": set(),
    "config": {"core"},
    "io": {"core"},  # the I/O wing: files in, files out (clfx/io/)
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
for _layer, _may in ALLOWED.items():
    if _layer not in ("core", "config", "io"):
        _may |= {"config", "core", "io"}
    elif _layer == "io":
        _may |= {"config"}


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


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def test_no_module_imports_itself_back():
    """No import circle between clfx's modules (any depth, function-level imports included), but graph <-> plan
    (RenderGraph.plan() hands the graph to the planner, the planner reads the graph's types)."""
    graph: dict[str, set[str]] = {}
    mods = {_module_name(p): p for p in _package_files()}
    for name, p in mods.items():
        deps = set()
        for _line, mod in _imports(p):
            while mod and mod not in mods:
                mod = mod.rpartition(".")[0]
            if mod and mod != name and not name.startswith(mod + "."):  # (a package's own __init__ is not a cycle)
                deps.add(mod)
        graph[name] = deps
    allowed = {frozenset({"clfx.graph", "clfx.plan"})}
    cycles = []
    # strongly connected components (Tarjan)
    index, low, stack, on, counter = {}, {}, [], set(), [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1 and frozenset(comp) not in allowed:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def _choice_lists(path: Path) -> list[tuple[int, tuple]]:
    """(line, values) of every literal list of choices in a file: a ``choices=`` keyword or the argument of a
    ``click.Choice(...)``, written as a tuple or list of constants."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not isinstance(node, ast.Call):
            continue
        args = [k.value for k in node.keywords if k.arg == "choices"]
        if isinstance(node.func, ast.Attribute) and node.func.attr == "Choice":
            args += node.args[:1]
        for a in args:
            if isinstance(a, (ast.Tuple, ast.List)) and a.elts and all(isinstance(e, ast.Constant) for e in a.elts):
                out.append((a.lineno, tuple(e.value for e in a.elts)))
    return out


def test_each_choice_list_is_written_once():
    """A list of choices (what # means, the depth meanings, the non-finite policies...) is written by the module
    that owns its meaning; a config field and a flag name that constant instead of copying the values."""
    seen: dict[tuple, list[str]] = {}
    for p in _package_files():
        for line, values in _choice_lists(p):
            seen.setdefault(values, []).append(f"{p.relative_to(ROOT)}:{line}")
    twice = {v: w for v, w in seen.items() if len(w) > 1}
    assert not twice, "choices written more than once:\n" + "\n".join(f"{v}: {', '.join(w)}" for v, w in twice.items())


def test_no_module_is_over_600_lines():
    """A module holds one job: none of clfx's is over 600 lines (split by job, as clfx/config, io and tune are)."""
    long = [f"{p.relative_to(ROOT)}: {n} lines" for p in _package_files()
            if (n := len(p.read_text().splitlines())) > 600]
    assert not long, "\n".join(long)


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
    files = sorted((PKG / "cli").glob("*.py")) + sorted((PKG / "config").glob("*.py")) + [PKG / "job.py",
                                                                                           PKG / "batch.py"]
    for p in files:
        src = p.read_text()
        if p.parent.name == "cli" and len(src.splitlines()) > 300:
            long.append(f"{p.relative_to(ROOT)}: {len(src.splitlines())} lines")
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not long, "\n".join(long)


#: the wings docs/design.md draws, bottom to top: each may import only the wings below it (the fine layers above
#: say which module of a wing may import which)
WINGS = ("core", "config", "io", "graph", "run", "tune", "cli")
#: the fine layers of each wing ("base": the modules that are no named layer: buffers, temporal, shot, agx...)
WING_OF = {"core": "core", "config": "config", "io": "io", "base": "graph", "graph": "graph", "plan": "graph",
           "passes": "graph", "device": "graph", "pipeline": "run", "job": "run", "batch": "run", "cluster": "run",
           "tune": "tune", "cli": "cli"}


def test_the_wings_go_one_way():
    """Coarse view of the same rule: core < config < io < graph (declarations, planning, passes, the device) <
    run (the frame processor, the job, the batch runner, the cluster) < tune < cli."""
    assert set(WING_OF) == set(ALLOWED)
    offenders = []
    for p in _package_files():
        wing = WING_OF[_layer_of_file(p)]
        for line, mod in _imports(p):
            target = _layer_of_module(mod)
            if target is not None and WINGS.index(WING_OF[target]) > WINGS.index(wing):
                offenders.append(f"{p.relative_to(ROOT)}:{line} ({wing}) imports {mod} ({WING_OF[target]})")
    assert not offenders, "imports against the wings' order:\n" + "\n".join(offenders)


def _reasoned(lines: list[str], node: ast.stmt, guarded: set[int]) -> bool:
    """An import in a function says why it is there: a comment on its line, on the comment line just above its
    block of imports, or a ``try`` around it that catches ImportError (an optional dependency)."""
    if node.lineno in guarded or "#" in lines[node.lineno - 1]:
        return True
    k = node.lineno - 2
    while k >= 0 and lines[k].strip().startswith(("from ", "import ")):
        if "#" in lines[k]:
            return True
        k -= 1
    return k >= 0 and lines[k].strip().startswith("#")


def test_function_level_imports_say_why():
    """An import inside a function is for a heavy or optional dependency (pyopencl, OpenImageIO where --help
    needs none, clfx[tune]'s Starlette, clfx[cluster]'s Dask, tomlkit, a Unix-only module) or the one allowed
    circle (graph -> plan), and says so; everything else is imported at the top."""
    offenders = []
    for p in _package_files():
        text = p.read_text()
        lines, tree = text.splitlines(), ast.parse(text, str(p))
        guarded = set()
        for t in ast.walk(tree):
            if isinstance(t, ast.Try) and any(
                    h.type is not None and "ImportError" in ast.unparse(h.type) for h in t.handlers):
                guarded |= {n.lineno for stmt in t.body for n in ast.walk(stmt)
                            if isinstance(n, (ast.Import, ast.ImportFrom))}
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for n in ast.walk(fn):
                    if isinstance(n, (ast.Import, ast.ImportFrom)) and not _reasoned(lines, n, guarded):
                        offenders.append(f"{p.relative_to(ROOT)}:{n.lineno}: {lines[n.lineno - 1].strip()}")
    assert not offenders, "imports inside functions without a reason:\n" + "\n".join(sorted(set(offenders)))


def test_the_command_line_loads_neither_openimageio_nor_pyopencl_for_help():
    """``clfx --help`` and a usage error stay quick: importing the CLI (every command registered) loads neither
    OpenImageIO nor pyopencl; the commands import them when they run."""
    import subprocess
    import sys

    code = "import sys, clfx.cli; print('OpenImageIO' in sys.modules, 'pyopencl' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0 and r.stdout.split() == ["False", "False"], r.stdout + r.stderr
