"""Reliability as a user meets it, run through the real command line: an output that is an input is refused
before anything is read; non-regular files, roles given twice and broken camera files give one-line errors;
memory is refused cleanly (exit 5) before a signal could end the process; SIGTERM and SIGKILL leave no
temporaries; --skip-existing redoes incomplete frames; the contact sheet is always the first frame's; alpha
is associated in EXR and unassociated in PNG."""
from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.files import create_temporary, remove_stale_temporaries
from clfx.io import read_image_file, write_image
from tests.conftest import _DEVICES, SHARED_DATA

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")


def _env():
    env = dict(os.environ)
    env["CLFX_DEVICE"] = _DEVICES[0][0].selector
    return env


def clfx(*args, cwd=None, timeout=300, prefix=()):
    return subprocess.run([*prefix, sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=_env(), timeout=timeout)


def _errors(r) -> list[str]:
    return [line for line in r.stderr.splitlines() if "error" in line]


def _digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def _gbuffer(path, w=24, h=14, seed=0):
    rng = np.random.default_rng(seed)
    write_image(path, rng.uniform(0, 2, (h, w, 4)).astype(np.float32), "float")
    return path


def _sequence(folder, n, w=24, h=14):
    folder.mkdir(exist_ok=True)
    for f in range(1, n + 1):
        _gbuffer(folder / f"in.{f:04d}.exr", w, h, seed=f)
    return str(folder / "in.%04d.exr")


# -- an output that is an input ---------------------------------------------------------------------------
def test_an_output_that_is_an_input_is_refused_and_the_input_is_untouched(tmp_path):
    y = _gbuffer(tmp_path / "y.exr")
    before = _digest(y)
    os.symlink(y, tmp_path / "link.exr")
    os.link(y, tmp_path / "hard.exr")
    for out in (y, tmp_path / "link.exr", tmp_path / "hard.exr", tmp_path / "sub" / ".." / "y.exr"):
        r = clfx("process", y, "-o", out)
        assert r.returncode == 2, r.stderr
        assert len(_errors(r)) == 1 and "never writes over its input" in r.stderr
        assert "color <-" not in r.stderr  # refused before anything was read
    r = clfx("process", y, "-o", tmp_path / "ok.png", "--contact-sheet", y)
    assert r.returncode == 2 and "contact sheet" in r.stderr
    assert _digest(y) == before and os.path.islink(tmp_path / "link.exr")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.exr", "link.exr", "y.exr"]


def test_an_in_place_sequence_is_refused(tmp_path):
    pattern = _sequence(tmp_path / "seq", 3)
    before = [_digest(tmp_path / "seq" / f"in.{f:04d}.exr") for f in (1, 2, 3)]
    r = clfx("process", pattern, "-o", pattern, "--frames", "1-3")
    assert r.returncode == 2 and "(frame 1)" in r.stderr and "never writes over its input" in r.stderr
    assert before == [_digest(tmp_path / "seq" / f"in.{f:04d}.exr") for f in (1, 2, 3)]
    # an AOV file that would land on an input of another frame is refused too
    r = clfx("process", pattern, "-o", tmp_path / "seq" / "out.%04d.png", "--frames", "1-3",
             "--camera", tmp_path / "seq" / "out.0001.png")
    assert r.returncode == 2, r.stderr


# -- inputs that are not files, roles twice, broken sidecars ----------------------------------------------
def test_non_regular_inputs_are_refused_at_once(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "adir").mkdir()
    for path, kind in ((fifo, "a FIFO (named pipe)"), (tmp_path / "adir", "a directory"), ("/dev/zero", "a character device")):
        for cmd in (("info", path), ("process", path, "-o", tmp_path / "o.png")):
            r = clfx(*cmd, timeout=60)  # a FIFO opened for reading would block for ever
            assert r.returncode == 1, (cmd, r.stderr)
            assert len(_errors(r)) == 1 and f"is {kind}, not a file" in r.stderr, r.stderr
    r = clfx("info", tmp_path / "missing.exr")
    assert r.returncode == 1 and _errors(r) == [f"clfx: error: {tmp_path / 'missing.exr'}: no such file"]


def test_a_role_given_twice_is_a_usage_error(tmp_path):
    a, b = _gbuffer(tmp_path / "a.exr"), _gbuffer(tmp_path / "b.exr", seed=1)
    r = clfx("process", f"color={a}", f"color={b}", "-o", tmp_path / "o.png")
    assert r.returncode == 2 and "the role color is given twice" in r.stderr
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("content,message", [
    (b"\xff\xfe{", "is not UTF-8 text"),
    (b'{"fov_y": "abc"}', "a value has the wrong type or shape"),
    (b'{"resolution": [24, 14], "fov_vertical_deg": 40, "world_to_camera": [[1, 0], [0, 1]]}', "must be 4x4"),
    (b'{"resolution": [24, 14], "fov_vertical_deg": 40, "world_to_camera": [[1, 0, 0, 0], "x"]}', "not a matrix of numbers"),
    (b'{"resolution": "big", "fov_vertical_deg": 40}', "wrong type or shape"),
    (b"[" * 100000, "nested too deeply"),
    (b"{", "is not valid JSON"),
])
def test_broken_camera_files_give_one_line_naming_the_file(tmp_path, content, message):
    y = _gbuffer(tmp_path / "y.exr")
    cam = tmp_path / "cam.json"
    cam.write_bytes(content)
    r = clfx("process", y, "-o", tmp_path / "o.png", "--camera", cam, "--ssao")
    assert r.returncode == 1, r.stderr
    errs = _errors(r)
    assert len(errs) == 1 and str(cam) in errs[0] and message in errs[0], r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.skipif(not (SHARED_DATA / "exr-damaged").is_dir(), reason=f"test data {SHARED_DATA} is missing")
def test_info_on_damaged_files_prints_one_line_each():
    files = sorted((SHARED_DATA / "exr-damaged").iterdir())
    r = clfx("info", *files, timeout=120)
    assert r.returncode == 1
    errs = _errors(r)
    assert errs and all(line.startswith("clfx: error: ") for line in errs)
    described = r.stdout.count(": format ")
    assert len(errs) + described == len(files), (len(errs), described, len(files))  # one line per bad file


def test_help_lists_every_exit_code():
    r = clfx("--help")
    text = " ".join(r.stdout.split())
    for code in ("0 ok", "1 failed", "2 usage", "3 some frames skipped", "4 no usable OpenCL device", "5 device error",
                 "130 interrupted", "143 stopped by SIGTERM"):
        assert code in text, code


# -- memory --------------------------------------------------------------------------------------------------
def test_max_memory_refuses_a_frame_that_does_not_fit(tmp_path):
    r = clfx("demo", "--size", "2048x2048", "--max-memory", "64MiB", "-o", tmp_path / "big.png")
    assert r.returncode == 5, r.stderr
    (err,) = _errors(r)
    assert "2048x2048 graph needs" in err and "MiB" in err and "--max-memory 64.0 MiB" in err
    assert list(tmp_path.iterdir()) == []
    cfg = tmp_path / "c.toml"
    cfg.write_text('[io]\nmax_memory = "1GiB"\n')
    r = clfx("demo", "--size", "64x36", "--config", cfg, "-o", tmp_path / "small.png")
    assert r.returncode == 0, r.stderr
    r = clfx("demo", "--size", "64x36", "--max-memory", "lots", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and "--max-memory must be a size" in r.stderr


@pytest.mark.skipif(_DEVICES and _DEVICES[0][0].type != "cpu", reason="the host budget applies to CPU devices")
def test_a_huge_frame_under_an_address_space_limit_is_a_clean_device_error(tmp_path):
    """Before: 16384x16384 passed the device's memory check and died with SIGSEGV under ulimit -v."""
    limit_kib = 6 * 1024 * 1024
    r = clfx("demo", "--size", "16384x16384", "-o", tmp_path / "huge.png", timeout=120,
             prefix=("bash", "-c", f'ulimit -v {limit_kib}; exec "$@"', "clfx"))
    assert r.returncode == 5, (r.returncode, r.stderr)
    (err,) = _errors(r)
    assert "16384x16384 graph needs" in err and "ulimit -v" in err
    assert list(tmp_path.iterdir()) == []


# -- frames: limits, missing runs, incomplete outputs, the contact sheet -----------------------------------
def test_frame_ranges_beyond_the_limit_say_so(tmp_path):
    r = clfx("process", "in.%04d.exr", "-o", tmp_path / "o.%04d.png", "--frames", "1-1000000000")
    assert r.returncode == 2 and "more than 10,000,000 frames" in r.stderr


def test_runs_of_missing_frames_are_summarised(tmp_path):
    pattern = _sequence(tmp_path / "seq", 2)
    r = clfx("process", pattern, "-o", tmp_path / "out" / "o.%04d.png", "--frames", "1-2000", "--skip-missing")
    assert r.returncode == 3, r.stderr
    lines = r.stderr.splitlines()
    assert sum("skipped" in line for line in lines) == 2  # the summary line and the final count
    assert "1998 frames skipped (3-2000): missing input" in r.stderr
    assert len(lines) < 12


def test_skip_existing_redoes_empty_and_truncated_outputs(tmp_path):
    pattern = _sequence(tmp_path / "seq", 3)
    out = tmp_path / "out"
    r = clfx("process", pattern, "-o", out / "o.%04d.exr", "--frames", "1-3")
    assert r.returncode == 0, r.stderr
    good = (out / "o.0003.exr").read_bytes()
    (out / "o.0001.exr").write_bytes(b"")
    (out / "o.0002.exr").write_bytes(good[: len(good) // 2])
    mtime3 = os.stat(out / "o.0003.exr").st_mtime_ns
    r = clfx("process", pattern, "-o", out / "o.%04d.exr", "--frames", "1-3", "--skip-existing")
    assert r.returncode == 0, r.stderr
    assert "o.0001.exr exists but is empty (0 bytes); processing the frame again" in r.stderr
    assert "o.0002.exr exists but" in r.stderr and "o.0003.exr exists but" not in r.stderr
    assert os.stat(out / "o.0003.exr").st_mtime_ns == mtime3  # the complete frame was left alone
    for f in (1, 2):
        img = read_image_file(out / f"o.{f:04d}.exr").parts[0]
        assert img.channels["R"].shape == (14, 24)
    # a complete file of the wrong size (another resolution's render) is redone too
    _gbuffer(out / "o.0003.exr", 8, 8)
    r = clfx("process", pattern, "-o", out / "o.%04d.exr", "--frames", "3", "--skip-existing")
    assert "is 8x8, not the input's 24x14" in r.stderr


def test_skip_existing_finds_a_cut_png_without_a_raw_libpng_line(tmp_path):
    """A PNG cut short by a killed writer is redone, and found by its chunk structure before libpng (which
    would print its own "libpng error: ..." line to the terminal) ever reads it."""
    pattern = _sequence(tmp_path / "seq", 2)
    out = tmp_path / "out"
    r = clfx("process", pattern, "-o", out / "o.%04d.png", "--frames", "1-2")
    assert r.returncode == 0, r.stderr
    good = (out / "o.0002.png").read_bytes()
    (out / "o.0002.png").write_bytes(good[: len(good) // 2])
    r = clfx("process", pattern, "-o", out / "o.%04d.png", "--frames", "1-2", "--skip-existing")
    assert r.returncode == 0, r.stderr
    assert "o.0002.png exists but is truncated or damaged" in r.stderr
    assert "libpng" not in r.stderr
    assert (out / "o.0002.png").read_bytes() == good  # redone, the same bytes


def test_the_output_folder_is_created(tmp_path):
    pattern = _sequence(tmp_path / "seq", 2)
    r = clfx("process", pattern, "-o", tmp_path / "new" / "deeper" / "o.%04d.png", "--frames", "1-2")
    assert r.returncode == 0, r.stderr
    assert "created the output folder" in r.stderr
    assert sorted(p.name for p in (tmp_path / "new" / "deeper").iterdir()) == ["o.0001.png", "o.0002.png"]
    # a contact sheet and AOV layers in folders of their own that do not exist yet: created as they are written
    r = clfx("process", pattern, "-o", tmp_path / "new2" / "o.%04d.exr", "--frames", "1-2", "--aov", "bloom",
             "--bloom", "--contact-sheet", tmp_path / "sheets" / "new" / "s.png")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "sheets" / "new" / "s.png").is_file() and (tmp_path / "new2" / "o.0001.aovs.exr").is_file()
    (tmp_path / "afile").write_text("x")
    r = clfx("process", pattern, "-o", tmp_path / "afile" / "o.%04d.png", "--frames", "1-2")
    assert r.returncode == 1 and "is not a folder" in r.stderr
    # a run that fails before writing (its input is missing) leaves no new folder behind
    r = clfx("process", tmp_path / "nope.exr", "-o", tmp_path / "never" / "made" / "o.png")
    assert r.returncode == 1 and not (tmp_path / "never").exists()


def test_the_contact_sheet_is_the_first_frame_of_the_range(tmp_path):
    pattern = _sequence(tmp_path / "seq", 4)
    digests = set()
    for k in range(3):
        r = clfx("process", pattern, "-o", tmp_path / f"run{k}" / "o.%04d.png", "--frames", "1-4", "--io-threads", "4",
                 "--contact-sheet", tmp_path / f"sheet{k}.png")
        assert r.returncode == 0, r.stderr
        digests.add(read_image_file(tmp_path / f"sheet{k}.png").parts[0].channels["R"].tobytes())
    r = clfx("process", str(tmp_path / "seq" / "in.0001.exr"), "-o", tmp_path / "single.png", "--frame", "1",
             "--contact-sheet", tmp_path / "sheet_single.png")
    assert r.returncode == 0, r.stderr
    assert digests == {read_image_file(tmp_path / "sheet_single.png").parts[0].channels["R"].tobytes()}


# -- alpha ---------------------------------------------------------------------------------------------------
def _raw(path):
    """The values as the file stores them (OpenImageIO would otherwise associate a PNG's alpha on reading)."""
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), config)
    px = inp.read_image(oiio.FLOAT)
    inp.close()
    return np.asarray(px).reshape(-1)


def _write_raw(path, value, fmt):
    spec = oiio.ImageSpec(1, 1, 4, fmt)
    spec.alpha_channel = 3
    if path.suffix == ".png":
        spec.attribute("oiio:UnassociatedAlpha", 1)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.array([[value]], np.float32))
    out.close()


def test_alpha_is_associated_in_exr_and_unassociated_in_png(tmp_path):
    """The issue's case: a 1x1 RGBA 0.5 input. Before: 0.345 in a PNG (multiplied by alpha again), 0.693 in
    an EXR. Now the PNG stores the unassociated colour and the EXR that colour times alpha, for either input."""
    _write_raw(tmp_path / "in.png", [0.5, 0.5, 0.5, 0.5], "uint8")  # unassociated sRGB 0.5
    _write_raw(tmp_path / "in.exr", [0.5, 0.5, 0.5, 0.5], "float")  # associated: straight colour 1.0
    flags = ("--tonemap", "None", "--no-dither")
    for src in ("png", "exr"):
        for dst in ("png", "exr"):
            r = clfx("process", tmp_path / f"in.{src}", "-o", tmp_path / f"{src}_to.{dst}", *flags)
            assert r.returncode == 0, r.stderr
    v = round(0.5 * 255) / 255
    np.testing.assert_allclose(_raw(tmp_path / "png_to.png"), [v, v, v, v], atol=0.5 / 255)  # a round trip
    np.testing.assert_allclose(_raw(tmp_path / "png_to.exr"), [v * v, v * v, v * v, v], atol=2e-3)
    np.testing.assert_allclose(_raw(tmp_path / "exr_to.png"), [1.0, 1.0, 1.0, v], atol=0.5 / 255)
    np.testing.assert_allclose(_raw(tmp_path / "exr_to.exr"), [0.5, 0.5, 0.5, 0.5], atol=1e-3)


# -- signals and temporaries ----------------------------------------------------------------------------------
def _dead_temporaries(folder, names, age=3600.0):
    """Temporaries of ``names`` made by a clfx process that then died (os._exit without cleaning up), aged by
    ``age`` seconds: what a SIGKILLed run leaves."""
    code = ("import os, sys, time; from clfx.files import create_temporary\n"
            "for n in sys.argv[2:]:\n"
            "    t = create_temporary(os.path.join(sys.argv[1], n)); os.write(t.fd, b'partial')\n"
            "    past = time.time() - float(os.environ['AGE']); os.utime(t.path, (past, past)); print(t.path)\n"
            "os._exit(0)")
    r = subprocess.run([sys.executable, "-c", code, str(folder), *names], capture_output=True, text=True,
                       env={**os.environ, "AGE": str(age)}, check=True)
    return [type(folder)(p) for p in r.stdout.split()]


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    stale = _dead_temporaries(tmp_path, ["o.0005.png", "o.0023.aovs.exr"])
    young = _dead_temporaries(tmp_path, ["o.0007.png"], age=0.0)  # just made: may be between creation and lock
    mine = create_temporary(tmp_path / "o.0001.png")
    past = time.time() - 3600
    os.utime(mine.path, (past, past))
    (tmp_path / ".notours.png").write_bytes(b"x")
    assert remove_stale_temporaries(tmp_path) == 2
    assert not any(p.exists() for p in stale) and mine.path.exists() and (tmp_path / ".notours.png").exists()
    assert young[0].exists()
    # and a run in that folder does it by itself
    stale = _dead_temporaries(tmp_path, ["o.0005.png", "o.0023.aovs.exr"])
    pattern = _sequence(tmp_path / "seq", 1)
    r = clfx("process", pattern, "-o", tmp_path / "o.%04d.png", "--frames", "1")
    assert r.returncode == 0 and "removed 2 stale temporaries" in r.stderr
    assert not any(p.exists() for p in stale)


def test_sigterm_stops_cleanly_with_143_and_leaves_no_temporaries(tmp_path):
    pattern = _sequence(tmp_path / "seq", 40, 320, 180)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "clfx.cli", "process", pattern, "-o", out / "o.%04d.exr",
                             "--frames", "1-40", "--aov", "bloom", "--bloom"], env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out.is_dir() and any(p.name.startswith("o.") for p in out.iterdir())):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in err.splitlines()[-1]
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if "clfx-tmp" in n], names
    beauties = [n for n in names if n.endswith(".exr") and ".aovs." not in n]
    assert 0 < len(beauties) < 40  # it stopped part-way
    for n in beauties:  # everything under a final name is complete
        assert read_image_file(out / n).parts[0].channels["R"].shape == (180, 320)
