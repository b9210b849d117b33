"""Issue 33's cases, each as it was attacked: planted links and foreign temporaries, paths that a file names,
hostile analyses and configuration, injection through names, bombs under the caps, and the newcomer's defects.
Each test's docstring says what happened before the fix; the test fails on that behaviour."""
from __future__ import annotations

import hashlib
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.io import write_image
from tests.conftest import _DEVICES
from tests.test_reliability import _dead_temporaries, _env, _errors, _gbuffer, _sequence, clfx

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")


def _tree(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder``: a link's target, a file's digest (links are never followed)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_symlink():
            out[str(p.relative_to(folder))] = ("link", os.readlink(p))
        elif p.is_file():
            out[str(p.relative_to(folder))] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def _report(case: str, r=None, peak: int | None = None, seconds: float | None = None, **more) -> None:
    """With TRUST_REPORT=FILE (not a CLFX_ name: clfx reads those), append what a case measured (exit code, the error line, peak RSS, seconds)
    as a JSON line: the closing note's table comes from a run, not from memory."""
    path = os.environ.get("TRUST_REPORT")
    if not path:
        return
    row = {"case": case, **more}
    if r is not None:
        errs = [ln for ln in r.stderr.splitlines() if "error" in ln.lower()]
        last = r.stderr.strip().splitlines()[-1:] or [""]
        row.update(exit=r.returncode, message=(errs[0] if errs else last[0])[:240])
    if peak is not None:
        row["peak_rss_mib"] = round(peak / 2**20)
    if seconds is not None:
        row["seconds"] = round(seconds, 2)
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")


def _rss_run(*args, cwd=None, timeout=300, env=None):
    """Run clfx through a small parent that reports the child's peak RSS (bytes) on its last stderr line."""
    code = ("import resource, subprocess, sys\n"
            "r = subprocess.run(sys.argv[1:])\n"
            "print('PEAK_RSS', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024, file=sys.stderr)\n"
            "sys.exit(r.returncode)")
    r = subprocess.run([sys.executable, "-c", code, sys.executable, "-m", "clfx.cli", *map(str, args)],
                       capture_output=True, text=True, cwd=cwd, env=env or _env(), timeout=timeout)
    peak = int(r.stderr.strip().splitlines()[-1].split()[1])
    return r, peak


# -- (1) planted links ---------------------------------------------------------------------------------------
def test_planted_links_redirect_no_write_and_nothing_else_changes(tmp_path):
    """Before: links named like the next few thousand pids' temporaries sent the PNG into the victim file, and
    ``out.png`` became a link to it; analysis JSONs and tune's Save used the same writer."""
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"precious")
    shared = tmp_path / "shared"
    shared.mkdir()
    host = hashlib.sha256(socket.gethostname().encode("utf-8", "surrogateescape")).hexdigest()[:16]  # as it was
    base = os.getpid()
    for pid in range(max(2, base - 200), base + 2000):  # the old names: .<stem>.clfx-tmp-<pid>-<n>-<host>.<ext>
        for n in (0, 1):
            (shared / f".out.clfx-tmp-{pid}-{n}-{host}.png").symlink_to(victim)
            (shared / f".shot.clfx-tmp-{pid}-{n}-{host}.json").symlink_to(victim)
    (shared / "out.png").symlink_to(victim)
    (shared / "shot.json").symlink_to(victim)
    (shared / "clfx.toml").symlink_to(victim)
    before = _tree(shared)

    src = _gbuffer(tmp_path / "in.exr")
    r = clfx("process", src, "-o", shared / "out.png", "--fov", "50")
    assert r.returncode == 0, r.stderr
    pattern = _sequence(tmp_path / "seq", 3)
    r = clfx("analyze", pattern, "-o", shared / "shot.json")
    assert r.returncode == 0, r.stderr
    from clfx.files import write_file_atomically  # tune's Save writes clfx.toml through it

    write_file_atomically(shared / "clfx.toml", "[graphics]\nssao_enabled = true\n")

    _report("planted links (4,400 old-pattern names + out.png, shot.json, clfx.toml)", r,
            victim_intact=victim.read_bytes() == b"precious", out_png_is_link=(shared / "out.png").is_symlink())
    assert victim.read_bytes() == b"precious"
    for name in ("out.png", "shot.json", "clfx.toml"):
        assert not (shared / name).is_symlink() and (shared / name).is_file()  # the name itself was replaced
    assert json.loads((shared / "shot.json").read_text())["frames"] == [1, 2, 3]
    after = _tree(shared)
    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
    assert changed == {"out.png", "shot.json", "clfx.toml"}, sorted(changed)[:5]


def test_a_guessed_temporary_name_is_never_opened(tmp_path, monkeypatch):
    """A link planted at the very name a temporary is about to take (its nonce guessed) is not followed: the
    creation refuses that name and takes another."""
    import clfx.files as files

    nonces = iter(["aaaaaaaaaaaaaaaa", "aaaaaaaaaaaaaaaa", "bbbbbbbbbbbbbbbb"])
    monkeypatch.setattr(files.secrets, "token_hex", lambda n: next(nonces))
    first = files.create_temporary(tmp_path / "o.png")
    name = first.path
    files.remove_temporary(first)
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious")
    name.symlink_to(victim)
    t = files.create_temporary(tmp_path / "o.png")
    try:
        assert t.path != name and "bbbbbbbbbbbbbbbb" in t.path.name
        os.write(t.fd, b"new")
        files.publish(t, tmp_path / "o.png")
    finally:
        t.close()
    assert victim.read_bytes() == b"precious" and name.is_symlink()
    assert (tmp_path / "o.png").read_bytes() == b"new"


# -- (9) the sweep: only provably dead temporaries of this user and host --------------------------------------
def test_the_sweep_removes_no_file_that_may_be_someone_elses(tmp_path):
    """Before: the sweep deleted a live temporary of a process in another PID namespace (same host name) and
    user files such as ``.notes.clfx-tmp-32765-7.txt`` whose pid was dead."""
    from clfx.files import remove_stale_temporaries

    old = time.time() - 3600
    notes = tmp_path / ".notes.clfx-tmp-32765-7.txt"  # a user's own file in the old name pattern
    notes.write_text("mine")
    (dead,) = _dead_temporaries(tmp_path, ["o.0001.png"])
    forged = dead.with_name(dead.name[:-20] + "0123456789abcdef.png")  # our pattern, a MAC that does not verify
    dead.rename(forged)
    (linked,) = _dead_temporaries(tmp_path, ["o.0002.png"])
    os.link(linked, tmp_path / "a-hard-link-to-it")  # a second name: someone else holds it too
    (as_link,) = _dead_temporaries(tmp_path, ["o.0003.png"])
    as_link.unlink()
    as_link.symlink_to(tmp_path / "elsewhere")
    # a live temporary of another process (another PID namespace looks just like this): it holds the lock
    code = ("import os, sys, time; from clfx.files import create_temporary\n"
            "t = create_temporary(os.path.join(sys.argv[1], 'o.0004.png')); os.write(t.fd, b'live')\n"
            "past = time.time() - 3600; os.utime(t.path, (past, past)); print(t.path, flush=True)\n"
            "sys.stdin.read()")
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        live = Path(holder.stdout.readline().strip())
        for p in (notes, forged, linked):
            os.utime(p, (old, old))
        assert remove_stale_temporaries(tmp_path) == 0
        for p in (notes, forged, linked, live):
            assert p.exists(), p
        assert as_link.is_symlink()
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    assert remove_stale_temporaries(tmp_path) == 1 and not live.exists()  # its process ended: now provably dead
    assert notes.exists() and forged.exists() and linked.exists()


# -- (2) paths that a file or flag names -----------------------------------------------------------------------
def _crypto_with_sidecar(path: Path, manif_file: str) -> Path:
    chans = ("R", "G", "B", "A", "ob00.R", "ob00.G", "ob00.B", "ob00.A")
    spec = oiio.ImageSpec(8, 8, len(chans), "float")
    spec.channelnames = chans
    for k, v in {"cryptomatte/abc1234/name": "ob", "cryptomatte/abc1234/hash": "MurmurHash3_32",
                 "cryptomatte/abc1234/conversion": "uint32_to_float32",
                 "cryptomatte/abc1234/manif_file": manif_file}.items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.zeros((8, 8, len(chans)), np.float32))
    out.close()
    return path


@pytest.mark.parametrize("manif, words", [
    ("/dev/zero", "not a file name relative to the image's folder"),
    ("fifo", "is a FIFO (named pipe), not a file"),
    ("../x/secret.json", "outside the image's folder"),
    ("link.json", "outside the image's folder"),
])
def test_a_manifest_sidecar_is_opened_only_inside_the_images_folder(tmp_path, manif, words):
    """Before: /dev/zero took 5.4 GB then MemoryError, a FIFO hung ``clfx info`` for ever, and
    ``../../../x/secret.json`` printed a JSON file's first key and value."""
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "secret.json").write_text('{"api_token": "s3cr3t-abc"}')
    img = tmp_path / "img"
    img.mkdir()
    os.mkfifo(img / "fifo")
    (img / "link.json").symlink_to(tmp_path / "x" / "secret.json")
    exr = _crypto_with_sidecar(img / "c.exr", manif)
    r = clfx("info", exr, timeout=30)
    assert "s3cr3t" not in r.stdout + r.stderr and "api_token" not in r.stdout + r.stderr
    assert words in r.stdout, r.stdout
    r, peak = _rss_run("process", exr, "-o", tmp_path / "o.png", "--matte", "cube", timeout=60)
    _report(f"manif_file {manif}", r, peak)
    assert r.returncode == 1 and "s3cr3t" not in r.stderr
    (err,) = _errors(r)
    assert "c.exr" in err and words in err, err
    assert peak < 2 << 30 and not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("flag", ["--config", "--shot-analysis"])
@pytest.mark.parametrize("kind", ["/dev/zero", "fifo"])
def test_config_and_shot_analysis_refuse_devices_and_fifos_at_once(tmp_path, flag, kind):
    """Before: ``--config`` and ``--shot-analysis`` read /dev/zero to 3.8 GB and hung on a FIFO."""
    path = kind
    if kind == "fifo":
        path = tmp_path / "fifo"
        os.mkfifo(path)
    src = _gbuffer(tmp_path / "in.exr")
    extra = ["--auto-exposure"] if flag == "--shot-analysis" else []
    t0 = time.monotonic()
    r, peak = _rss_run("process", src, "-o", tmp_path / "o.png", flag, path, *extra, timeout=60)
    _report(f"{flag} {kind}", r, peak, time.monotonic() - t0)
    assert time.monotonic() - t0 < 30 and r.returncode in (1, 2), r.stderr
    (err,) = _errors(r)
    assert ("a character device" if kind == "/dev/zero" else "a FIFO (named pipe)") in err, err
    assert "must be a regular file" in err and peak < 1 << 30 and not (tmp_path / "o.png").exists()


# -- (4) analyses are data ------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, words", [
    (float("nan"), "NaN is not a number JSON allows"),
    (1e308, "exposure_ev of frame 3 is 1e+308, not a finite number in [-10, 10]"),
])
def test_a_bad_number_in_a_shot_analysis_fails_the_run_before_any_frame(tmp_path, value, words):
    """Before: a NaN exposure gave a black frame and exit 0; 1e308 failed every frame with a raw OverflowError."""
    from clfx.shot import HIST_BINS, ShotAnalysis

    pattern = _sequence(tmp_path / "seq", 4)
    ShotAnalysis([1, 2, 3, 4], np.zeros((4, HIST_BINS), np.int64), [0.0] * 4, [], [0.0] * 4).save(tmp_path / "a.json")
    doc = json.loads((tmp_path / "a.json").read_text())
    doc["exposure_ev"][2] = value
    (tmp_path / "a.json").write_text(json.dumps(doc))
    r = clfx("process", pattern, "-o", tmp_path / "out" / "o.%04d.png", "--frames", "1-4", "--auto-exposure",
             "--shot-analysis", tmp_path / "a.json")
    _report(f"shot analysis exposure {value}", r, written=(tmp_path / "out").exists())
    assert r.returncode == 1
    (err,) = _errors(r)
    assert "a.json" in err and words in err and "OverflowError" not in r.stderr, err
    assert "frame 1 failed" not in r.stderr and not (tmp_path / "out").exists()  # one line, before any frame


# -- (6) wildcards in linear time ---------------------------------------------------------------------------------
def test_a_backtracking_matte_pattern_is_linear_time():
    """Before: ``--matte "*a*a*a*b"`` on a name of 5,000 ``a``s ran for 14+ minutes and ignored SIGTERM."""
    from clfx.cryptomatte import Wildcard

    name = "a" * 4096  # the longest name a manifest may hold
    t0 = time.perf_counter()
    assert not Wildcard("*a*a*a*b").fullmatch(name)
    assert not Wildcard("*a" * 100 + "*b").fullmatch(name)
    assert Wildcard("*a*a*a*").fullmatch(name) and Wildcard("a?a*").fullmatch(name)
    _report("--matte *a*a*a*b on 4096 a's", seconds=time.perf_counter() - t0)
    assert time.perf_counter() - t0 < 2.0


# -- (7) names shown safely -------------------------------------------------------------------------------------
def test_a_newline_in_a_file_name_forges_no_log_line(tmp_path):
    """Before: an input named ``nl\\nFAKE: frame 9 ok.exr`` printed a line that looked like clfx's own."""
    name = "nl\nFAKE: frame 9 ok.exr"
    r = clfx("process", tmp_path / name, "-o", tmp_path / "o.png")
    assert r.returncode == 1
    assert not any(line.startswith("FAKE") for line in r.stderr.splitlines())
    assert "nl\\nFAKE: frame 9 ok.exr" in r.stderr
    bad = tmp_path / "e\x1b[2Jx.exr"
    _gbuffer(bad)
    r = clfx("info", bad)
    assert r.returncode == 0 and "\x1b" not in r.stdout and "e\\x1b[2Jx.exr" in r.stdout


# -- (8) bombs under the pixel cap ---------------------------------------------------------------------------------
def test_an_exr_whose_display_window_is_huge_is_refused_before_decoding(tmp_path):
    """Before: a 393-byte EXR (11000x11000 display window, 1-pixel data window) ran with 11.6 GB peak RSS."""
    from tests.test_nothing_lost import _window_bomb

    bomb = _window_bomb(tmp_path / "bomb.exr", 11000)
    assert bomb.stat().st_size < 1000
    r, peak = _rss_run("process", bomb, "-o", tmp_path / "o.png", "--depth-meaning", "distance", "--max-memory",
                       "4GiB", timeout=120)
    _report("EXR 11000^2 display window, 1 px data", r, peak)
    assert r.returncode == 5, r.stderr
    (err,) = _errors(r)
    assert "bomb.exr" in err and "--max-memory" in err and "MemoryError" not in r.stderr, err
    assert peak < 1500 << 20, f"peak RSS {peak >> 20} MiB"
    assert not (tmp_path / "o.png").exists()


def test_a_png_bomb_under_the_pixel_cap_is_refused_before_decoding(tmp_path):
    """Before: a 940 KB PNG under the pixel cap ran with 11.6 GB peak RSS; two of them under ``ulimit -v`` died
    with a raw numpy allocation message."""
    from tests.test_nothing_lost import _png_bomb

    bomb = _png_bomb(tmp_path / "bomb.png", 11000, 11000)
    r, peak = _rss_run("process", bomb, "-o", tmp_path / "o.png", "--max-memory", "4GiB", timeout=120)
    _report("PNG 11000^2 under the pixel cap", r, peak)
    assert r.returncode == 5, r.stderr
    (err,) = _errors(r)
    assert "bomb.png" in err and "--max-memory" in err and "numpy" not in r.stderr.lower(), err
    assert peak < 1500 << 20, f"peak RSS {peak >> 20} MiB"


# -- (10) hostile configuration, a LUT named but missing, the contact sheet, a frame finished on disk ------------
@pytest.mark.parametrize("kind", ["deep header", "huge integer"])
def test_hostile_toml_is_one_usage_line_quickly(tmp_path, kind):
    """Before: a 100,000-level dotted header took 26 s; a 10^6-digit integer was a raw ValueError (exit 1)."""
    text = ("[" + ".".join(["a"] * 100_000) + "]\n") if kind == "deep header" else \
        "[graphics]\nssao_samples = " + "9" * 1_000_000 + "\n"
    (tmp_path / "h.toml").write_text(text)
    t0 = time.monotonic()
    r = clfx("process", _gbuffer(tmp_path / "in.exr"), "-o", tmp_path / "o.png", "--config", tmp_path / "h.toml")
    _report(f"TOML {kind}", r, seconds=time.monotonic() - t0)
    assert time.monotonic() - t0 < 5 and r.returncode == 2, r.stderr  # 15.7 s here before (26 s in the report)
    (err,) = _errors(r)
    assert "h.toml" in err and "Traceback" not in r.stderr and len(err) < 400, err


def test_a_deeply_nested_environment_value_is_refused_in_one_line(tmp_path):
    """Before: ``CLFX_MATTE`` as a 50,000-deep array was a raw RecursionError."""
    env = dict(_env(), CLFX_MATTE="[" * 50_000 + "]" * 50_000)
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "process", str(_gbuffer(tmp_path / "in.exr")), "-o",
                        str(tmp_path / "o.png")], capture_output=True, text=True, env=env, timeout=60)
    _report("CLFX_MATTE 50,000-deep array", r)
    assert r.returncode == 2 and "RecursionError" not in r.stderr, r.stderr
    (err,) = _errors(r)
    assert "CLFX_MATTE" in err, err


def test_a_lut_file_that_does_not_exist_is_refused_even_when_unused(tmp_path):
    """Before: ``--lut /nonexistent.cube`` without ``--tonemap Lut`` exited 0 and recorded the path."""
    r = clfx("process", _gbuffer(tmp_path / "in.exr"), "-o", tmp_path / "o.png", "--lut", tmp_path / "none.cube")
    _report("--lut missing.cube without --tonemap Lut", r)
    assert r.returncode in (1, 2) and not (tmp_path / "o.png").exists(), r.stderr
    (err,) = _errors(r)
    assert "none.cube" in err and "no such file" in err, err


def test_a_contact_sheet_that_cannot_be_written_fails_only_itself(tmp_path):
    """Before: on a full disk the contact sheet's failure marked frame 1 failed though its PNG was complete (the
    disk fills up after the frames: the sheet's write fails with ENOSPC, injected here; test_nothing_lost does
    it on a real full tmpfs where it can mount one)."""
    code = ("import errno, sys\n"
            "import clfx.batch as b\n"
            "def full(self, *a): raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "b.BatchRunner._write_sheet = full\n"
            "from clfx.cli import main\n"
            "sys.argv = ['clfx'] + sys.argv[1:]\n"
            "main()")
    pattern = _sequence(tmp_path / "seq", 2)
    r = subprocess.run([sys.executable, "-c", code, "process", pattern, "-o", str(tmp_path / "out" / "o.%04d.png"),
                        "--frames", "1-2", "--contact-sheet", str(tmp_path / "sheet.png")], capture_output=True,
                       text=True, env=_env(), timeout=120)
    _report("contact sheet ENOSPC after 2 frames", r, frames_on_disk=len(list((tmp_path / "out").iterdir())))
    assert r.returncode == 1, r.stderr
    assert "2 frames: 2 written" in r.stderr and "frame 1 failed" not in r.stderr, r.stderr
    lines = r.stderr.splitlines()
    assert any("contact sheet" in e and "sheet.png" in e and "No space left" in e for e in lines), r.stderr
    assert lines[-1].endswith("the contact sheet not written in " + lines[-1].split(" in ")[-1])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["o.0001.png", "o.0002.png"]
    assert not (tmp_path / "sheet.png").exists()


def test_a_frame_complete_on_disk_when_the_tries_run_out_is_reported_ok(tmp_path):
    """Before: a frame whose try wrote it and then lost its results was reported failed after ``--retries``."""
    from clfx.cluster import _ClusterRun
    from clfx.config import load_config
    from clfx.job import Job

    job = Job.from_config(load_config(cwd=tmp_path, env={}), [str(tmp_path / "in.%04d.exr")],
                          str(tmp_path / "o.%04d.exr"), frames=[1, 2])
    run = object.__new__(_ClusterRun)
    run.job, run.run_id, run.final, run.fail_fast, run.stop = job, "run-1", {}, False, False
    got = []
    run.on_result = got.append
    write_image(tmp_path / "o.0001.exr", np.ones((4, 4, 4), np.float32), "half", metadata={"clfx:run": "run-1"})
    write_image(tmp_path / "o.0002.exr", np.ones((4, 4, 4), np.float32), "half", metadata={"clfx:run": "other"})
    run.give_up(1, "no try left")
    run.give_up(2, "no try left")
    assert [(r.frame, r.status) for r in got] == [(1, "ok"), (2, "failed")]


# -- the newcomer's defects -------------------------------------------------------------------------------------------
def test_analyze_in_the_frames_own_folder(tmp_path):
    """Before: ``clfx analyze shot.%04d.exr -o shot.json`` in the frames' folder said "no frames on disk"."""
    _sequence(tmp_path, 3)
    for spec in ("in.%04d.exr", "./in.%04d.exr"):
        r = clfx("analyze", spec, "-o", "shot.json", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert json.loads((tmp_path / "shot.json").read_text())["frames"] == [1, 2, 3]


def test_analyze_takes_one_camera_file_and_counts_missing_frames(tmp_path):
    """Before: analyze advised ``--camera cam.json`` then refused it ("needs exactly one frame token"), and
    ``--skip-missing`` said 5 frames metered with one missing."""
    _sequence(tmp_path, 5)
    (tmp_path / "in.0004.exr").unlink()
    eye = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    (tmp_path / "cam.json").write_text(json.dumps({"fov_vertical_deg": 50.0, "world_to_camera": eye}))
    r = clfx("analyze", "in.%04d.exr", "-o", "shot.json", "--frames", "1-5", "--skip-missing", "--camera",
             "cam.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "4 frames metered, 1 missing (4)" in r.stderr, r.stderr


def test_skip_existing_redoes_a_frame_whose_aov_file_is_gone(tmp_path):
    """Before: with ``out/shot.0003.aovs.exr`` deleted, ``--aov ... --skip-existing`` said frame 3 "exists"."""
    pattern = _sequence(tmp_path / "seq", 3)
    args = ["process", pattern, "-o", tmp_path / "out" / "o.%04d.exr", "--frames", "1-3", "--aov", "bloom",
            "--bloom", "--skip-existing"]
    assert clfx(*args).returncode == 0
    (tmp_path / "out" / "o.0003.aovs.exr").unlink()
    r = clfx(*args)
    assert r.returncode == 0 and "3 frames: 1 written, 2 already there" in r.stderr, r.stderr
    assert (tmp_path / "out" / "o.0003.aovs.exr").is_file()


def test_a_missing_channel_names_the_pass_the_layer_and_the_switch(tmp_path):
    """Before: after tune's Save wrote ./clfx.toml (ssao_enabled = true), a plain ``clfx process`` failed with
    "no depth channel found", naming neither SSAO nor ./clfx.toml; a tagged file's other channels were listed
    as if usable."""
    (tmp_path / "clfx.toml").write_text("[graphics]\nssao_enabled = true\n")
    src = _gbuffer(tmp_path / "final.exr")
    r = clfx("process", src, "-o", "y.png", "--fov", "50", cwd=tmp_path)
    assert r.returncode == 1
    (err,) = _errors(r)
    assert "ssao_enabled = true, set by" in err and "clfx.toml" in err and "--no-ssao turns it off" in err, err
    assert "configuration files applied" in r.stderr and "clfx.toml" in r.stderr.splitlines()[0]
    r = clfx("process", f"color={src}", "-o", "y.png", "--fov", "50", "--ssao", cwd=tmp_path)
    (err,) = _errors(r)
    assert "set by the command line" in err and "a tagged file gives only its own role" in err, err


def test_aov_names_are_checked_before_any_frame_is_read(tmp_path):
    """Before: ``--aov sao`` and ``--aov ssgi`` with SSGI off failed after reading the frame, exit 1, no names."""
    src = _gbuffer(tmp_path / "in.exr")
    r = clfx("process", src, "-o", tmp_path / "o.exr", "--aov", "ssgi")
    assert r.returncode == 2
    (err,) = _errors(r)
    assert "--ssgi turns on the pass that writes it" in err and "this chain writes: output" in err, err
    r = clfx("process", src, "-o", tmp_path / "o.exr", "--aov", "sao", "--ssao", "--fov", "50")
    (err,) = _errors(r)
    assert r.returncode == 2 and "did you mean 'ssao" in err, err
    assert clfx("process", src, "-o", tmp_path / "o.exr", "--aov", "scene_color").returncode == 0


def test_frame_token_mistakes_are_usage_errors(tmp_path):
    """Before: frame-token errors exited 1 where the README says 2."""
    pattern = _sequence(tmp_path / "seq", 2)
    assert clfx("process", pattern, "-o", tmp_path / "o.png", "--frames", "1-2").returncode == 2
    assert clfx("process", pattern, "-o", tmp_path / "o.%04d.png").returncode == 2


def test_a_run_stopped_by_a_failure_says_which_frames_it_never_tried(tmp_path):
    """Before: ``--frames 1001-1005`` with 1004 missing said "4 frames: 3 written, 1 failed"; 1005 was never
    tried nor mentioned."""
    folder = tmp_path / "seq"
    folder.mkdir()
    for f in (1001, 1002, 1003, 1005):
        _gbuffer(folder / f"s.{f}.exr", seed=f)
    r = clfx("process", folder / "s.####.exr", "-o", tmp_path / "out" / "o.####.png", "--frames", "1001-1005")
    assert r.returncode == 1
    summary = r.stderr.strip().splitlines()[-1]
    assert summary.startswith("clfx: 5 frames:"), summary
    written = int(summary.split("frames: ")[1].split(" written")[0])
    untried = int(summary.split("failed, ")[1].split(" not tried")[0]) if "not tried" in summary else 0
    assert written + 1 + untried == 5 and written == len(list((tmp_path / "out").iterdir()))


@pytest.mark.parametrize("env, args, words", [
    ({"CLFX_DEVICE": "tpu"}, [], "no OpenCL device matches 'tpu' (from CLFX_DEVICE)"),
    ({}, ["--config", "p.toml"], "p.toml: unknown renderer preset 'blendr' (did you mean 'blender'?)"),
    ({}, ["--config", "t.toml"], "t.toml: ColorGrading.tonemap_algorithm must be one of"),
    ({"CLFX_SSAO_ENABLED": "yes"}, [], "environment CLFX_SSAO_ENABLED: "),
])
def test_configuration_errors_name_their_source_and_suggest(tmp_path, env, args, words):
    """Before: ``CLFX_DEVICE=cuda``, ``preset = "blendr"`` and ``tonemap = "acse"`` errors named neither the
    layer that set them nor what was meant."""
    (tmp_path / "p.toml").write_text('[io]\npreset = "blendr"\n')
    (tmp_path / "t.toml").write_text('[graphics.color_grading]\ntonemap_algorithm = "acse"\n')
    e = dict(_env(), **env)
    if "CLFX_DEVICE" in env:
        e["CLFX_DEVICE"] = env["CLFX_DEVICE"]
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "process", str(_gbuffer(tmp_path / "in.exr")), "-o",
                        str(tmp_path / "o.png"), *args], capture_output=True, text=True, cwd=tmp_path, env=e,
                       timeout=120)
    assert r.returncode in (2, 4), r.stderr
    assert words in r.stderr, r.stderr
    if "t.toml" in args:
        assert "(did you mean 'Aces'?)" in r.stderr


@pytest.mark.parametrize("command", ["demo", "settings", "config", "reference", "graph"])
def test_a_commands_own_options_come_first_in_its_help(command):
    """Before: ``clfx demo --help`` was 421 lines with ``-o``, ``--size`` and ``--plain`` at line 391+."""
    r = subprocess.run([sys.executable, "-m", "clfx.cli", command, "--help"], capture_output=True, text=True,
                       env=_env(), timeout=60)
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    first = next(k for k, line in enumerate(lines) if line.endswith(":") and not line.startswith(" "))
    assert lines[first] == f"Options of clfx {command}:", lines[first]
    sections = [k for k, line in enumerate(lines) if line.startswith("Passes: ")]
    assert sections and first < sections[0]


def test_docs_link_their_pictures_from_their_own_folder():
    """Before: docs/tune.md and docs/color.md linked ``docs/docs/...``; docs/quality.md showed a command without
    ``-o``; the demo scripts left out ``--plain``."""
    root = Path(__file__).resolve().parent.parent
    import re

    for md in (root / "docs").glob("*.md"):
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md.read_text()):
            assert (md.parent / target).is_file(), f"{md.name} links {target}, which is not there"
    for script in ("demo_images.sh", "effects_sheet.sh"):
        assert "demo --plain" in (root / "tools" / script).read_text()
