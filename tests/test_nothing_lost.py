"""Nothing lost on a failing disk or a failing farm, nothing taken in from a hostile file: every write is
checked (a full disk fails the frame, exit 1, and leaves no broken file under a final name), size bombs are
refused from their headers before any allocation, temporaries of farm hosts with long common names never
collide, long output names are checked up front, and what reaches the terminal is one clean line.

The full-disk cases use a real 200 KB tmpfs where the test may mount one (root on Linux); the same cases run
everywhere with an injected writer failure (a writer that behaves as OpenImageIO's PNG and TIFF writers do on
a full disk)."""
from __future__ import annotations

import os
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.batch import output_problem
from clfx.errors import DeviceError, InputError
from tests.conftest import _DEVICES
from tests.test_reliability import _env, _errors, _gbuffer, _sequence, clfx

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")


def _outputs(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if not p.name.startswith("."))


def _assert_every_file_complete(folder: Path) -> None:
    """What a run left under final names reads back in full; no temporary is left."""
    for p in _outputs(folder):
        assert output_problem(str(p)) is None, (p, output_problem(str(p)))
    assert not [p.name for p in folder.iterdir() if "clfx-tmp" in p.name]


# -- (1) write errors: a real full disk ----------------------------------------------------------------------
@pytest.fixture
def full_disk(tmp_path):
    """A 200 KB tmpfs (root only); skips where it cannot be mounted."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if os.geteuid() != 0 or sys.platform != "linux":
        pytest.skip("mounting a small tmpfs needs root on Linux; the injected-failure tests cover this case")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.parametrize("ext", ["png", "tif", "exr"])
def test_a_full_disk_fails_the_sequence_and_leaves_only_complete_files(tmp_path, full_disk, ext):
    pattern = _sequence(tmp_path / "seq", 6, 256, 192)
    r = clfx("process", pattern, "-o", full_disk / f"o.%04d.{ext}", "--frames", "1-6", "--keep-going")
    assert r.returncode == 1, r.stderr
    assert "6 written" not in r.stderr
    assert "write failed" in r.stderr or "No space left" in r.stderr, r.stderr
    _assert_every_file_complete(full_disk)
    written = int(r.stderr.split(" frames: ")[1].split(" written")[0])
    assert written == len(_outputs(full_disk)) < 6  # what it says it wrote is what is there, in full


@pytest.mark.parametrize("ext", ["png", "tif", "jpg"])
def test_a_full_disk_fails_a_single_frame_with_one_line(tmp_path, full_disk, ext):
    src = _gbuffer(tmp_path / "in.exr", 512, 384)
    r = clfx("process", src, "-o", full_disk / f"o.{ext}", "--frame", "1")
    assert r.returncode == 1, r.stderr
    (err,) = _errors(r)
    assert f"o.{ext}" in err and ("write failed" in err or "not written" in err), err
    assert _outputs(full_disk) == [] and not list(full_disk.iterdir())


def test_a_full_disk_fails_the_contact_sheet(tmp_path, full_disk):
    pattern = _sequence(tmp_path / "seq", 2, 512, 384)
    r = clfx("process", pattern, "-o", tmp_path / "out" / "o.%04d.exr", "--frames", "1-2",
             "--contact-sheet", full_disk / "sheet.png")
    assert r.returncode == 1, r.stderr
    assert "sheet.png: write failed" in r.stderr
    assert not list(full_disk.iterdir())


# -- (1) write errors: injected ----------------------------------------------------------------------------
#: runs clfx with OpenImageIO's writer replaced by one that fails as the real ones do on a full disk
_INJECT = r"""
import os, sys
import OpenImageIO as oiio
mode = os.environ["CLFX_TEST_WRITER"]
real_create = oiio.ImageOutput.create
class Failing:
    def __init__(self, out): self.out, self.err = out, ""
    def open(self, *a): return self.out.open(*a)
    def write_image(self, data):
        ok = self.out.write_image(data)
        if mode == "short-write":  # PNG on a full disk: True, with the error kept
            self.err = "Write error at position 8192, could only write 3635/8192 bytes"
        return ok and mode != "false-write"
    def close(self):
        ok = self.out.close()
        if mode == "close":  # TIFF on a full disk: close() fails to write the directory
            self.err = "TIFFWriteDirectory failed"
            return False
        return ok
    def geterror(self):
        e, self.err = self.err, ""
        return e + self.out.geterror()
oiio.ImageOutput.create = staticmethod(lambda name, *a: Failing(real_create(name, *a)))
if mode == "fsync":
    import errno
    def fsync(fd): raise OSError(errno.ENOSPC, "No space left on device")
    os.fsync = fsync
from clfx.cli import main
sys.argv = ["clfx"] + sys.argv[1:]
main()
"""


def _clfx_failing(mode, *args):
    env = dict(_env(), CLFX_TEST_WRITER=mode)
    return subprocess.run([sys.executable, "-c", _INJECT, *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=300)


@pytest.mark.parametrize("mode,ext,message", [
    ("short-write", "png", "could only write 3635/8192 bytes"),
    ("false-write", "tif", "write failed"),
    ("close", "tif", "TIFFWriteDirectory failed"),
    ("fsync", "png", "No space left on device"),
    ("fsync", "exr", "No space left on device"),
])
def test_an_injected_write_failure_fails_every_frame_and_publishes_nothing(tmp_path, mode, ext, message):
    pattern = _sequence(tmp_path / "seq", 3)
    out = tmp_path / "out"
    out.mkdir()
    (out / f"o.0002.{ext}").write_bytes(b"an earlier good frame")  # never overwritten by a failed write
    r = _clfx_failing(mode, "process", pattern, "-o", out / f"o.%04d.{ext}", "--frames", "1-3", "--keep-going")
    assert r.returncode == 1, r.stderr
    assert "3 frames: 0 written, 0 already there, 0 skipped, 3 failed" in r.stderr, r.stderr
    assert message in r.stderr
    assert [p.name for p in out.iterdir()] == [f"o.0002.{ext}"]
    assert (out / f"o.0002.{ext}").read_bytes() == b"an earlier good frame"
    r = _clfx_failing(mode, "process", pattern.replace("%04d", "0001"), "-o", out / f"one.{ext}", "--frame", "1")
    assert r.returncode == 1 and len(_errors(r)) == 1 and message in _errors(r)[0], r.stderr


def test_the_tiff_writers_benign_close_message_is_not_a_failure(tmp_path):
    """OpenImageIO's TIFF writer leaves "failed TIFFWriteCustomDirectory() of the Exif data" after every good
    file: that alone must not fail a write."""
    from clfx.io import write_image

    p = write_image(tmp_path / "ok.tif", np.full((8, 8, 4), 0.5, np.float32), 16)
    assert output_problem(str(p)) is None


# -- (6) size bombs --------------------------------------------------------------------------------------------
def _window_bomb(path, display=20000):
    """A tiny EXR whose 1-pixel data window sits in a ``display`` x ``display`` display window."""
    spec = oiio.ImageSpec(1, 1, 4, oiio.HALF)
    spec.full_x = spec.full_y = 0
    spec.full_width = spec.full_height = display
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.ones((1, 1, 4), np.float16))
    out.close()
    return path


def _png_bomb(path, w, h):
    """A real PNG of ``w`` x ``h`` black 8-bit RGB pixels, compressed (zlib) to a few hundred KB."""
    def chunk(kind, data):
        return len(data).to_bytes(4, "big") + kind + data + zlib.crc32(kind + data).to_bytes(4, "big")

    comp = zlib.compressobj(9)
    row = b"\0" * (1 + 3 * w)
    idat = b"".join(comp.compress(row) for _ in range(h)) + comp.flush()
    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))
    return path


def test_a_display_window_bomb_is_refused_from_its_header(tmp_path):
    bomb = _window_bomb(tmp_path / "bomb.exr")
    assert bomb.stat().st_size < 1000
    r = clfx("process", bomb, "-o", tmp_path / "o.png", "--frame", "1", timeout=60)
    assert r.returncode == 1, r.stderr
    (err,) = _errors(r)
    assert "bomb.exr" in err and "20000x20000" in err and "--max-pixels" in err, err
    assert "MemoryError" not in r.stderr and "Traceback" not in r.stderr
    # the memory budget alone refuses it too, when the pixel cap is lifted
    r = clfx("process", bomb, "-o", tmp_path / "o.png", "--frame", "1", "--max-pixels", "0", "--max-memory", "1GiB",
             timeout=60)
    assert r.returncode == 5, r.stderr
    (err,) = _errors(r)
    assert "bomb.exr" in err and "--max-memory" in err, err
    assert not (tmp_path / "o.png").exists()


def test_a_png_decompression_bomb_is_refused_and_a_real_frame_still_reads(tmp_path):
    bomb = _png_bomb(tmp_path / "bomb.png", 12000, 12000)  # 144 Mpx of black in about 400 KB
    assert bomb.stat().st_size < 600_000
    r = clfx("process", bomb, "-o", tmp_path / "o.png", "--frame", "1", "--depth-meaning", "distance", timeout=60)
    assert r.returncode == 1, r.stderr
    (err,) = _errors(r)
    assert "bomb.png" in err and "12000x12000" in err and "134,217,728" in err, err
    # a cap the user sets: a smaller real frame over it is refused, one under it is processed
    small = _gbuffer(tmp_path / "in.exr", 64, 48)
    r = clfx("process", small, "-o", tmp_path / "o.exr", "--frame", "1", "--max-pixels", "3000")
    assert r.returncode == 1 and "64x48 pixels" in r.stderr, r.stderr
    r = clfx("process", small, "-o", tmp_path / "o.exr", "--frame", "1", "--max-pixels", "4000")
    assert r.returncode == 0, r.stderr


def test_read_limits_apply_before_any_allocation():
    from clfx.limits import ReadLimits

    lim = ReadLimits(max_pixels=1000, max_bytes=1 << 20)
    lim.check("a.exr", (20, 20), [(10, 10, 4)])
    with pytest.raises(InputError, match="a.exr: .*2000x2000"):
        lim.check("a.exr", (2000, 2000), [(1, 1, 4)])
    with pytest.raises(InputError, match="data window"):
        lim.check("a.exr", (10, 10), [(5000, 1, 4)])
    big = ReadLimits(max_pixels=0, max_bytes=1 << 20)
    with pytest.raises(DeviceError, match="needs 3.8 MiB"):
        big.check("a.exr", (500, 500), [(500, 500, 4)])


# -- (7) temporaries on shared folders and long names ------------------------------------------------------
def test_hosts_with_a_long_common_name_get_different_temporary_tags():
    code = ("import socket, sys; socket.gethostname = lambda: sys.argv[1]; import clfx.files as f; print(f._HOST)")
    tags = {subprocess.run([sys.executable, "-c", code, name], capture_output=True, text=True, check=True).stdout
            for name in ("gke-render-farm-default-pool-8c2f1a9d-wxyz", "gke-render-farm-default-pool-8c2f1a9d-abcd")}
    assert len(tags) == 2


def test_another_hosts_temporary_is_never_removed(tmp_path):
    from clfx.files import _HOST, remove_stale_temporaries
    from tests.test_reliability import _dead_temporaries

    (mine,) = _dead_temporaries(tmp_path, ["o.0001.png"])
    other = mine.with_name(mine.name.replace(_HOST, "0123456789abcdef"))  # the same name but another host's tag
    mine.rename(other)
    assert remove_stale_temporaries(tmp_path) == 0 and other.exists()


def test_a_long_output_name_is_written_and_a_too_long_one_refused_up_front(tmp_path):
    from clfx.files import create_temporary, remove_temporary
    from clfx.io import write_image

    name = "a" * 248 + ".png"  # 252 bytes: its temporary must still fit in 255
    t = create_temporary(tmp_path / name)
    assert len(t.path.name.encode()) <= 255
    remove_temporary(t)
    uni = "é" * 124 + ".png"  # 252 bytes of two-byte characters: shortened on a character boundary
    t = create_temporary(tmp_path / uni)
    assert t.path.name.encode().decode("utf-8")
    remove_temporary(t)
    src = _gbuffer(tmp_path / "in.exr")
    r = clfx("process", src, "-o", tmp_path / name, "--frame", "1")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / name).is_file() and output_problem(str(tmp_path / name)) is None
    write_image(tmp_path / uni, np.zeros((4, 4, 3), np.float32))
    r = clfx("process", src, "-o", tmp_path / ("b" * 256 + ".png"), "--frame", "1")
    assert r.returncode == 1, r.stderr
    (err,) = _errors(r)
    assert "the file name is 260 bytes long" in err and "frame" not in err.split("error:")[0]
    assert "processing" not in r.stderr and not list(tmp_path.glob("b*"))


# -- (8) what reaches the terminal -------------------------------------------------------------------------------
def test_control_characters_in_names_are_escaped_on_the_terminal(tmp_path):
    name = "a\x1b]0;pwned\x07\x1b[2J.exr"
    r = clfx("process", tmp_path / name, "-o", tmp_path / "o.png", "--frame", "1")
    assert r.returncode == 1
    assert "\x1b" not in r.stderr and "\x07" not in r.stderr
    (err,) = _errors(r)
    assert "a\\x1b]0;pwned\\x07\\x1b[2J.exr: no such file" in err
    src = _gbuffer(tmp_path / "in.exr")
    r = clfx("-v", "process", src, "-o", tmp_path / ("o\x1b[31m.png"), "--frame", "1")
    assert r.returncode == 0 and "\x1b" not in r.stderr and "o\\x1b[31m.png" in r.stderr


def test_a_huge_camera_matrix_is_one_line_with_no_python_warning(tmp_path):
    import json

    src = _gbuffer(tmp_path / "in.exr")
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"world_to_camera": [[1e308] * 4] * 4, "fov_vertical_deg": 40}))
    r = clfx("process", src, "-o", tmp_path / "o.png", "--frame", "1", "--camera", cam)
    assert r.returncode == 1, r.stderr
    assert "Warning" not in r.stderr and "overflow" not in r.stderr, r.stderr
    (err,) = _errors(r)
    assert "cam.json" in err
