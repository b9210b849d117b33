"""The typed [io] and [cluster] tables (clfx.config.IoOptions, ClusterOptions): every value is checked when it is
set, from a file or the environment, and a bad one is a SettingsError (exit 2) naming the key, where it came from
and what is allowed - never Python's own words from deep inside a run."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clfx.config import ClusterOptions, IoOptions, load_config
from clfx.errors import EXIT_USAGE, SettingsError

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("toml, words", [
    ("[io]\nbits = 7", ["[io] bits must be one of 8, 16, half, float; got 7"]),
    ("[io]\nio_threads = \"many\"", ["[io] io_threads must be a number; got 'many'"]),
    ("[io]\nio_threads = -5", ["[io] io_threads = -5 is outside its range [1, 64]"]),
    ("[io]\nio_threads = " + "9" * 400, ["[io] io_threads = 999999999999... is outside its range [1, 64]"]),
    ("[io]\nhash_style = \"maya\"", ["[io] hash_style must be one of nuke, blender, oiio"]),
    ("[io]\nmax_memory = \"lots\"", ["[io] max_memory must be a size"]),
    ("[io]\naov = 3", ["[io] aov must be a list of names"]),
    ("[cluster]\nchunk_size = -1", ["[cluster] chunk_size = -1 is outside its range [1, 100000]"]),
    ("[cluster]\nretries = \"x\"", ["[cluster] retries must be a number; got 'x'"]),
    ("[cluster]\nfail_fast = 1", ["[cluster] fail_fast must be true or false"]),
    ("a = " + "[" * 2000 + "]" * 2000, ["nested too deeply"]),
])
def test_bad_values_in_a_file_name_the_key_the_file_and_the_range(tmp_path, toml, words):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    with pytest.raises(SettingsError) as exc:
        load_config(str(cfg), cwd=tmp_path, env={})
    msg = str(exc.value)
    assert str(cfg) in msg and all(w in msg for w in words), msg
    assert exc.value.exit_code == EXIT_USAGE


def test_bad_values_in_the_environment_name_the_variable():
    with pytest.raises(SettingsError, match=r"environment CLFX_IO_BITS: \[io\] bits must be one of 8, 16, half"):
        load_config(env={"CLFX_IO_BITS": "7"})
    with pytest.raises(SettingsError, match=r"environment CLFX_CLUSTER_RETRIES: \[cluster\] retries = 500"):
        load_config(env={"CLFX_CLUSTER_RETRIES": "500"})


def test_good_values_are_typed_and_layered(tmp_path):
    (tmp_path / "clfx.toml").write_text('[io]\nbits = "HALF"\nio_threads = 4\naov = "ssao, bloom"\n'
                                        '[cluster]\nchunk_size = 5\n')
    cfg = load_config(cwd=tmp_path, env={"CLFX_IO_IO_THREADS": "8", "CLFX_CLUSTER_RETRIES": "0"})
    assert cfg.io.bits == "half" and cfg.io.io_threads == 8 and cfg.io.aov == ("ssao", "bloom")
    assert cfg.cluster.chunk_size == 5 and cfg.cluster.retries == 0
    assert cfg.io.get("camera") is None and cfg.io.get("camera", "x") == "x" and cfg.io["hash_style"] == "nuke"
    # a round trip through TOML keeps every value
    again = tmp_path / "again.toml"
    again.write_text(cfg.to_toml())
    back = load_config(str(again), cwd=tmp_path / "none", env={})
    assert dict(back.io.items()) == dict(cfg.io.items()) and dict(back.cluster.items()) == dict(cfg.cluster.items())


def test_defaults_are_defined_once():
    """The defaults of the [io] and [cluster] options live in their classes."""
    assert IoOptions().io_threads == 2 and IoOptions().hash_style == "nuke" and ClusterOptions().retries == 2
    with pytest.raises(SettingsError, match=r"IoOptions has no setting 'io_thread' \(did you mean 'io_threads'\?\)"):
        IoOptions().io_thread = 3


def test_the_cli_exits_2_with_one_line(tmp_path):
    (tmp_path / "clfx.toml").write_text("[io]\nbits = 7\n")
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "demo", "--size", "16x16", "-o", str(tmp_path / "o.png")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), "HOME": str(tmp_path)})
    assert r.returncode == 2, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and "clfx.toml: [io] bits must be one of" in errors[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "o.png").exists()
