"""The on-disk program cache: a second runtime loads what the first built; a change to a kernel's text or to
any header it includes (however deep) builds again; a damaged entry is rebuilt; CLFX_NO_CACHE turns it off;
programs of one plan are built in parallel."""
from __future__ import annotations

import numpy as np
import pyopencl as cl
import pytest

from clfx.device.runtime import ProgramCache, Runtime, include_digest
from clfx.plan import Program


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("CLFX_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("CLFX_NO_CACHE", raising=False)
    return tmp_path / "cache" / "programs"


def _fresh(runtime) -> Runtime:
    return Runtime(runtime.device, runtime.info)


def _program(folder, body="o[0] = VALUE;") -> Program:
    (folder / "inc").mkdir(exist_ok=True)
    if not (folder / "inc" / "outer.h").exists():
        (folder / "inc" / "outer.h").write_text('#include "inner.h"\n')
        (folder / "inc" / "inner.h").write_text("#define VALUE 1.0f\n")
    src = '#include "outer.h"\n__kernel void k(__global float* o) { ' + body + " }\n"
    return Program(None, src, "test.cl", (), (str(folder / "inc"),))


def _run(rt: Runtime, program: Program) -> float:
    _, prg = rt.build(program)
    buf = cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, size=4)
    cl.enqueue_nd_range_kernel(rt.queue, _k(prg, buf), (1,), None)
    out = np.zeros(1, np.float32)
    cl.enqueue_copy(rt.queue, out, buf)
    return float(out[0])


def _k(prg, buf):
    k = cl.Kernel(prg, "k")
    k.set_args(buf)
    return k


def test_a_second_runtime_loads_from_disk(runtime, tmp_path, cache_dir):
    a = _fresh(runtime)
    assert _run(a, _program(tmp_path)) == 1.0 and (a.build_count, a.cache_hits) == (1, 0)
    assert len(list(cache_dir.glob("*.bin"))) == 1
    b = _fresh(runtime)
    assert _run(b, _program(tmp_path)) == 1.0 and (b.build_count, b.cache_hits) == (0, 1)


def test_a_change_to_a_nested_include_builds_again(runtime, tmp_path, cache_dir):
    a = _fresh(runtime)
    assert _run(a, _program(tmp_path)) == 1.0
    (tmp_path / "inc" / "inner.h").write_text("#define VALUE 2.0f\n")  # two includes deep
    b = _fresh(runtime)
    assert _run(b, _program(tmp_path)) == 2.0 and (b.build_count, b.cache_hits) == (1, 0)
    assert _run(_fresh(runtime), _program(tmp_path, "o[0] = VALUE + 1.0f;")) == 3.0  # and a change to the text


def test_a_damaged_entry_is_rebuilt(runtime, tmp_path, cache_dir):
    _run(_fresh(runtime), _program(tmp_path))
    (entry,) = cache_dir.glob("*.bin")
    entry.write_bytes(b"not a program binary")
    b = _fresh(runtime)
    assert _run(b, _program(tmp_path)) == 1.0 and b.build_count == 1
    assert entry.read_bytes() != b"not a program binary"  # replaced by the new build


def test_clfx_no_cache_turns_it_off(runtime, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("CLFX_NO_CACHE", "1")
    a = _fresh(runtime)
    assert a.cache is None
    _run(a, _program(tmp_path))
    assert not cache_dir.exists() or not list(cache_dir.glob("*.bin"))


def test_the_digest_follows_includes_and_ignores_missing_ones(tmp_path):
    (tmp_path / "a.h").write_text('#include "b.h"\n')
    (tmp_path / "b.h").write_text("x\n")
    d1 = include_digest('#include "a.h"\n#include "missing.h"\n', [str(tmp_path)])
    (tmp_path / "b.h").write_text("y\n")
    assert include_digest('#include "a.h"\n#include "missing.h"\n', [str(tmp_path)]) != d1


def test_build_all_builds_each_program_once_in_parallel(runtime, tmp_path, cache_dir):
    rt = _fresh(runtime)
    progs = [_program(tmp_path, f"o[0] = VALUE + {k}.0f;") for k in range(4)]
    rt.build_all(progs + progs)  # duplicates are built once
    assert rt.build_count == 4
    assert [_run(rt, p) for p in progs] == [1.0, 2.0, 3.0, 4.0] and rt.build_count == 4
    assert isinstance(ProgramCache.for_device(rt.info), ProgramCache)
