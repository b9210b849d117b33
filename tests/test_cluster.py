"""Sequences on a Dask cluster (LocalCluster of worker processes on 127.0.0.1) and render-farm chunking.

Every cluster here binds to loopback only and is closed by the test (or the CLI run) that started it.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.cluster import chunk_frames, default_chunk_size, farm_chunks, parse_chunk, select_chunk
from clfx.errors import UsageError
from tests.test_batch import W, H, _write_frame, gbuffer  # noqa: F401 - the fixture

pytest.importorskip("distributed", reason="the cluster tests need clfx[cluster] (dask[distributed])")

FRAMES = 12
CHAIN = ("--fov", "50", "--ssao", "--bloom", "--dof", "--no-dither")


def clfx(*args, cwd=None, env=None):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=e, timeout=600)


@pytest.fixture
def shot(tmp_path, gbuffer):  # noqa: F811
    src = tmp_path / "in"
    src.mkdir()
    for f in range(1, FRAMES + 1):
        _write_frame(src / f"shot.{f:04d}.exr", gbuffer, f)
    return tmp_path


def _pixels(folder: Path) -> dict[str, np.ndarray]:
    return {p.name: oiio.ImageBuf(str(p)).get_pixels(oiio.FLOAT) for p in sorted(folder.glob("*.exr"))}


def _run(shot, out: str, *extra, frames=f"1-{FRAMES}"):
    (shot / out).mkdir(exist_ok=True)
    r = clfx("process", shot / "in/shot.%04d.exr", "-o", shot / out / "o.%04d.exr", "--frames", frames, *CHAIN,
             "--json", *extra)
    rows = [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]
    return r, rows


# ---------------------------------------------------------------------------------------------------
# chunking
# ---------------------------------------------------------------------------------------------------
def test_chunks_cover_every_frame_once():
    frames = list(range(1001, 1101))
    for n in (1, 3, 7, 100):
        parts = [select_chunk(frames, k, n) for k in range(1, n + 1)]
        assert sum(parts, []) == frames and max(map(len, parts)) - min(map(len, parts)) <= 1
    assert sum(chunk_frames(frames, 7), []) == frames
    assert farm_chunks(frames, count=4) == [frames[0:25], frames[25:50], frames[50:75], frames[75:100]]
    assert default_chunk_size(48, 2) == 6 and default_chunk_size(5, 8) == 1 and default_chunk_size(10000, 2) == 50
    for bad in ("0/3", "4/3", "a/b", "3"):
        with pytest.raises(UsageError):
            parse_chunk(bad)
    with pytest.raises(UsageError, match="only 3 frames"):
        select_chunk([1, 2, 3], 1, 4)


# ---------------------------------------------------------------------------------------------------
# the same pixels, locally and on clusters of 1 and 3 workers, with any chunk size
# ---------------------------------------------------------------------------------------------------
def test_cluster_runs_are_bit_identical_to_a_local_run(shot):
    r, rows = _run(shot, "local")
    assert r.returncode == 0, r.stderr
    want = _pixels(shot / "local")
    assert len(want) == FRAMES
    for name, extra in (("c1", ("--cluster", "local:1")), ("c3", ("--cluster", "local:3", "--chunk-size", "1")),
                        ("c2", ("--cluster", "local:2", "--chunk-size", "5"))):
        r, rows = _run(shot, name, *extra)
        assert r.returncode == 0, r.stderr
        assert sorted(x["frame"] for x in rows) == list(range(1, FRAMES + 1))  # each frame reported once
        assert all(x["status"] == "ok" for x in rows)
        got = _pixels(shot / name)
        assert got.keys() == want.keys() and all(np.array_equal(got[k], want[k]) for k in want), name
        assert "cluster:" in r.stderr and "Scheduler at" not in r.stderr  # Dask's own INFO lines stay quiet
    workers = {x["device"].split(":")[0] for x in rows}
    assert len(workers) == 2  # both workers of the last cluster took chunks


def test_farm_task_list_commands_reproduce_the_shot(shot):
    r, _ = _run(shot, "local")
    assert r.returncode == 0, r.stderr
    args = [str(shot / "in/shot.%04d.exr"), "-o", str(shot / "farm/o.%04d.exr"), "--frames", f"1-{FRAMES}", *CHAIN]
    f = clfx("farm", "--tasks", "3", "--", *args)
    assert f.returncode == 0, f.stderr
    doc = json.loads(f.stdout)
    assert doc["frames"] == FRAMES and [t["frames"] for t in doc["tasks"]] == ["1-4", "5-8", "9-12"]
    (shot / "farm").mkdir()
    for t in doc["tasks"]:
        assert t["command"][:2] == ["clfx", "process"] and "--frames" in t["command"]
        r = clfx(*t["command"][1:])
        assert r.returncode == 0, r.stderr
    a, b = _pixels(shot / "local"), _pixels(shot / "farm")
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    # --chunk K/N picks the same frames as the task list
    r = clfx("process", *args[:2], str(shot / "k/o.%04d.exr"), "--frames", f"1-{FRAMES}", *CHAIN, "--chunk", "2/3")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (shot / "k").glob("*.exr")) == [f"o.{f:04d}.exr" for f in range(5, 9)]
    bad = clfx("farm", "--", *args[:3])
    assert bad.returncode == 2 and "--frames" in bad.stderr
    many = clfx("farm", "--tasks", "50", "--", *args)  # more tasks than frames: said in --tasks' words
    assert many.returncode == 2 and f"--tasks 50: only {FRAMES} frames" in many.stderr and "--chunk " not in many.stderr


# ---------------------------------------------------------------------------------------------------
# nothing lost, nothing done twice
# ---------------------------------------------------------------------------------------------------
def test_a_killed_worker_has_its_chunk_retried(shot, tmp_path):
    """Kill one worker process of a LocalCluster mid-run: every frame is still written once, complete, and the
    pixels equal a local run's."""
    from clfx.batch import BatchRunner, Job, output_problem
    from clfx.camera import Camera
    from clfx.cluster import open_client, run_on_cluster
    from clfx.settings import GraphicsSettings

    s = GraphicsSettings()
    s.ssao_enabled = s.bloom_enabled = s.depth_of_field.enabled = True
    s.color_grading.dither = False

    def job(out):
        (shot / out).mkdir(exist_ok=True)
        return Job(inputs=[str(shot / "in/shot.%04d.exr")], output=str(shot / out / "o.%04d.exr"),
                   frames=list(range(1, FRAMES + 1)), settings=s, bits="half",
                   camera=Camera.from_fov(W, H, 50.0), metadata={"Software": "test"})

    local = BatchRunner(job("local")).run()
    assert local.exit_code == 0
    client, cluster = open_client(local_workers=2)
    killed = []
    try:
        pids = client.run(os.getpid)  # worker address -> pid

        def on_result(r):
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                killed.append(busy[0])
                os.kill(pids[busy[0]], signal.SIGKILL)

        rep = run_on_cluster(job("cl"), client, chunk_size=2, on_result=on_result)
    finally:
        client.close()
        cluster.close()
    _sweep_after_kill(shot / "cl")  # the killed worker's temporary, as the next clfx run does
    assert not list((shot / "cl").glob(".*clfx-tmp*"))
    assert killed, "no worker was busy when the first frame came back"
    assert sorted(r.frame for r in rep.results) == list(range(1, FRAMES + 1))  # each frame once
    assert rep.exit_code == 0 and all(r.status == "ok" for r in rep.results), [r.error for r in rep.results]
    for f in range(1, FRAMES + 1):
        assert output_problem(str(shot / "cl" / f"o.{f:04d}.exr")) is None
    a, b = _pixels(shot / "local"), _pixels(shot / "cl")
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_missing_frame_with_and_without_skip_missing(shot):
    os.remove(shot / "in/shot.0005.exr")
    r, rows = _run(shot, "a", "--cluster", "local:2")
    assert r.returncode == 1, r.stderr  # the failed frame does not stop the others (no --fail-fast)
    by = {x["frame"]: x for x in rows}
    assert by[5]["status"] == "failed" and "missing input" in by[5]["error"]
    assert sum(1 for x in rows if x["status"] == "ok") == FRAMES - 1
    assert "trying it again" not in r.stderr  # a missing input is not retried
    r, rows = _run(shot, "b", "--cluster", "local:2", "--skip-missing")
    assert r.returncode == 3, r.stderr
    assert {x["frame"]: x["status"] for x in rows}[5] == "skipped"


def test_skip_existing_and_config_table(shot):
    (shot / "clfx.toml").write_text('[cluster]\ncluster = "local:2"\nchunk_size = 3\n')
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "process", str(shot / "in/shot.%04d.exr"), "-o",
                        str(shot / "o/o.%04d.exr"), "--frames", f"1-{FRAMES}", *CHAIN, "--json"],
                       capture_output=True, text=True, cwd=shot, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "2 workers, 4 chunks of 3 frames" in r.stderr
    r2 = subprocess.run([sys.executable, "-m", "clfx.cli", "process", str(shot / "in/shot.%04d.exr"), "-o",
                         str(shot / "o/o.%04d.exr"), "--frames", f"1-{FRAMES}", *CHAIN, "--json", "--skip-existing"],
                        capture_output=True, text=True, cwd=shot, timeout=600)
    assert r2.returncode == 0, r2.stderr
    assert {json.loads(x)["status"] for x in r2.stdout.splitlines()} == {"exists"}


def test_without_dask_the_error_names_the_extra(shot):
    code = ("import sys; sys.modules['distributed'] = None; from clfx.cli import main; "
            f"sys.argv = ['clfx', 'process', {str(shot / 'in/shot.%04d.exr')!r}, '-o', "
            f"{str(shot / 'x.%04d.exr')!r}, '--frames', '1-2', '--scheduler', 'tcp://127.0.0.1:1']; main()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == \
        "clfx: error: running on a Dask cluster needs Dask: pip install 'clfx[cluster]'"


def test_unreachable_scheduler_is_one_line_and_quick(shot):
    """Nothing listens on the port: said at once (a TCP probe), not after Dask's 30 s of retries (Dask's own
    connect timeout is left at its default here)."""
    import time

    t0 = time.monotonic()
    r = clfx("process", shot / "in/shot.%04d.exr", "-o", shot / "x.%04d.exr", "--frames", "1-2",
             "--scheduler", "tcp://127.0.0.1:9")
    took = time.monotonic() - t0
    assert r.returncode == 1
    errs = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errs) == 1 and "cannot reach the Dask scheduler tcp://127.0.0.1:9" in errs[0], r.stderr
    assert "is it running" in errs[0]
    assert not list(shot.glob("x.*"))
    assert took < 25, took  # the process start and imports included; the old way waited 30 s for Dask


def test_a_frame_failing_every_try_is_reported_and_fail_fast_stops(shot):
    (shot / "in/shot.0004.exr").write_bytes(b"not an exr at all")
    r, rows = _run(shot, "a", "--cluster", "local:2", "--retries", "1", "--chunk-size", "2")
    assert r.returncode == 1, r.stderr
    by = {x["frame"]: x for x in rows}
    assert sorted(by) == list(range(1, FRAMES + 1)) and by[4]["status"] == "failed"
    assert sum(1 for x in rows if x["status"] == "ok") == FRAMES - 1
    assert "frame 4 failed" in r.stderr and "trying it again (1 of 1)" in r.stderr
    r, rows = _run(shot, "b", "--cluster", "local:1", "--chunk-size", "1", "--fail-fast", "--retries", "0")
    assert r.returncode == 1, r.stderr
    assert {x["frame"]: x["status"] for x in rows}[4] == "failed"
    assert len(rows) < FRAMES  # the chunks after the failure were cancelled


def test_opencue_example_builds_one_chunked_layer(monkeypatch):
    """examples/farm/opencue_submit.py against a stand-in for PyOutline (not installable here): one Shell layer
    over the range, chunked, whose command is clfx process with OpenCue's chunk tokens."""
    import importlib.util
    import types

    made = {}

    class Outline:
        def __init__(self, name, **kw):
            made["outline"], self.layers = (name, kw), []

        def add_layer(self, layer):
            self.layers.append(layer)

    class Shell:
        def __init__(self, name, **kw):
            self.name, self.kw = name, kw

    outline = types.ModuleType("outline")
    outline.Outline = Outline
    modules = types.ModuleType("outline.modules")
    shell = types.ModuleType("outline.modules.shell")
    shell.Shell = Shell
    outline.modules, modules.shell = modules, shell
    for name, mod in (("outline", outline), ("outline.modules", modules), ("outline.modules.shell", shell)):
        monkeypatch.setitem(sys.modules, name, mod)
    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location("opencue_submit", root / "examples/farm/opencue_submit.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    ol = ex.build("/s/in.%04d.exr", "/s/out.%04d.exr", "1001-1100", ["--ssao"], "x", "shot010")
    (layer,) = ol.layers
    assert layer.kw["range"] == "1001-1100" and layer.kw["chunk"] == ex.CHUNK
    cmd = layer.kw["command"]
    assert cmd[:2] == ["clfx", "process"] and cmd[-2:] == ["--frames", "#FRAME_START#-#FRAME_END#"]
    from clfx.cli.process import process

    process.make_context("process", cmd[2:-1] + ["1001-1010"])  # the rest parses as clfx process arguments


def test_local_workers_spread_over_a_hosts_gpus(monkeypatch):
    """On a host with several GPUs, LocalCluster worker k takes GPU k mod count; named devices win."""
    from clfx.batch import Job
    from clfx.cluster import spread_devices
    from clfx.settings import GraphicsSettings

    monkeypatch.delenv("CLFX_DEVICE", raising=False)
    job = Job(inputs=["x.%04d.exr"], output="y.%04d.exr", frames=[1], settings=GraphicsSettings())
    gpus = ["0:0", "0:1"]
    assert [spread_devices(job, k, gpus).devices for k in range(3)] == [("0:0",), ("0:1",), ("0:0",)]
    assert spread_devices(job, 1, ["0:0"]).devices == (None,)  # one GPU: the default rule
    assert spread_devices(job, "tcp://10.0.0.5:4000", gpus).devices == (None,)  # a remote worker's own choice
    named = Job(inputs=job.inputs, output=job.output, frames=[1], settings=job.settings, devices=("pocl",))
    assert spread_devices(named, 1, gpus).devices == ("pocl",)
    monkeypatch.setenv("CLFX_DEVICE", "0:1")
    assert spread_devices(job, 0, gpus).devices == (None,)


def test_a_workers_exit_code_reaches_the_client():
    """A frame that failed on a worker with a device error (exit 5) makes the cluster run exit 5 too."""
    from clfx.cluster import _result

    r = _result({"frame": 3, "status": "failed", "output": "o.0003.exr", "error": "device error: out of memory",
                 "exit_code": 5})
    assert r.exit_code == 5 and r.error == "device error: out of memory"


# ---------------------------------------------------------------------------------------------------
# faults: every frame is written, failed or skipped, never absent; exit 0 only with every frame on disk
# ---------------------------------------------------------------------------------------------------
def _worker_pids(pid: int) -> list[int]:
    """The Dask worker processes a `clfx process --cluster local:N` run spawned (not its resource tracker)."""
    import psutil

    out = []
    for ch in psutil.Process(pid).children(recursive=True):
        try:
            cmd = " ".join(ch.cmdline())
        except psutil.Error:
            continue
        if "multiprocessing" in cmd and "resource_tracker" not in cmd:
            out.append(ch.pid)
    return out


def _assert_outputs_complete(folder: Path, rows: list[dict], frames: range) -> None:
    """Every frame has exactly one result, and every "ok" frame reads back in full from disk."""
    from clfx.batch import output_problem

    assert sorted(x["frame"] for x in rows) == list(frames), sorted(x["frame"] for x in rows)
    for x in rows:
        if x["status"] == "ok":
            assert output_problem(x["output"]) is None, x
    assert not list(folder.glob(".*clfx-tmp*"))


def test_killing_every_worker_at_once_loses_no_frame(shot):
    """Before: "0 frames: 0 written, 0 failed", exit 0, most frames missing (the scattered job was lost and the
    cancelled chunks skipped). Now the job is scattered again and the chunks resubmitted."""
    import time

    out = shot / "all"
    out.mkdir()
    log = open(shot / "stderr.txt", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "clfx.cli", "process", shot / "in/shot.%04d.exr", "-o",
                             out / "o.%04d.exr", "--frames", f"1-{FRAMES}", *CHAIN, "--json", "--cluster", "local:2",
                             "--chunk-size", "2"], stdout=subprocess.PIPE, stderr=log, text=True)
    first = proc.stdout.readline()  # the first frame's result: both workers are busy with the shot
    assert first.startswith("{"), (shot / "stderr.txt").read_text()
    pids = _worker_pids(proc.pid)
    assert len(pids) == 2, pids
    t0 = time.monotonic()
    for p in pids:
        os.kill(p, signal.SIGKILL)
    assert time.monotonic() - t0 < 0.05
    rest = proc.stdout.read()  # what readline() buffered, and the rest
    proc.wait(timeout=600)
    err = (shot / "stderr.txt").read_text()
    rows = [json.loads(x) for x in (first + rest).splitlines() if x.startswith("{")]
    if sum(1 for x in rows if x["status"] == "ok") == FRAMES:
        assert proc.returncode == 0, err
    else:
        assert proc.returncode == 1, err
    _sweep_after_kill(out)
    _assert_outputs_complete(out, rows, range(1, FRAMES + 1))
    assert proc.returncode == 0, err  # two tries left per frame: the shot completes
    assert f"{FRAMES} frames: {FRAMES} written" in err


def _sweep_after_kill(folder: Path) -> None:
    """What the next clfx run into ``folder`` does with the temporaries of SIGKILLed workers: remove the dead
    ones - which the sweep recognises only once they are STALE_AFTER_S old (a younger one may be a live writer's
    in another PID namespace), so wait for that first."""
    import time

    from clfx.files import STALE_AFTER_S, remove_stale_temporaries

    temps = list(folder.glob(".*clfx-tmp*"))
    if temps:
        newest = max(p.stat().st_mtime for p in temps)
        time.sleep(max(0.0, STALE_AFTER_S + 0.5 - (time.time() - newest)))
    remove_stale_temporaries(folder)


def _cluster_job(shot, out):
    from clfx.batch import Job
    from clfx.camera import Camera
    from clfx.settings import GraphicsSettings

    s = GraphicsSettings()
    s.ssao_enabled = s.bloom_enabled = True
    (shot / out).mkdir(exist_ok=True)
    return Job(inputs=[str(shot / "in/shot.%04d.exr")], output=str(shot / out / "o.%04d.exr"),
               frames=list(range(1, FRAMES + 1)), settings=s, bits="half", camera=Camera.from_fov(W, H, 50.0))


def _rows(rep) -> list[dict]:
    return [json.loads(r.to_json()) for r in rep.results]


def test_killing_the_busiest_worker_again_and_again_accounts_for_every_frame(shot):
    from clfx.cluster import open_client, run_on_cluster

    client, cluster = open_client(local_workers=2)
    kills = []
    try:
        def on_result(r):
            if len(kills) >= 4:
                return
            pids = client.run(os.getpid, on_error="ignore")  # a worker just killed does not answer
            busy = [w for w, keys in client.processing().items() if keys and w in pids]
            if busy:
                kills.append(busy[0])
                os.kill(pids[busy[0]], signal.SIGKILL)

        rep = run_on_cluster(_cluster_job(shot, "k"), client, chunk_size=2, retries=2, on_result=on_result)
    finally:
        client.close()
        cluster.close()
    _sweep_after_kill(shot / "k")
    assert len(kills) >= 2, kills
    rows = _rows(rep)
    _assert_outputs_complete(shot / "k", rows, range(1, FRAMES + 1))
    ok = sum(1 for x in rows if x["status"] == "ok")
    assert (rep.exit_code == 0) == (ok == FRAMES), rows


def test_a_stopped_worker_times_out_and_its_chunks_go_elsewhere(shot):
    """SIGSTOP one worker mid-shot: before, the shot waited for ever. Now, after --chunk-timeout without a
    finished frame, the worker is dropped from the run and its chunks go to the other one."""
    import time

    from clfx.cluster import open_client, run_on_cluster
    from clfx.errors import UsageError as _UsageError

    client, cluster = open_client(local_workers=2)
    stopped = []
    try:
        with pytest.raises(_UsageError, match="chunk timeout"):
            run_on_cluster(_cluster_job(shot, "x"), client, chunk_timeout=0)
        pids = client.run(os.getpid)

        def on_result(r):
            if stopped:
                return
            busy = [w for w, keys in client.processing().items() if keys and w in pids]
            if busy:
                stopped.append(pids[busy[0]])
                os.kill(stopped[0], signal.SIGSTOP)

        # Watchdog: before, 2 runs in 9 never ended (a chunk queued on the dropped worker was never taken back) and
        # cold kernel builds got both workers dropped. Now the run must end by itself; if it has not after 150 s,
        # every worker is killed (which ends it) and the test fails.
        import threading

        hung = threading.Event()

        def kill_all():
            hung.set()
            for p in pids.values():
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass

        watchdog = threading.Timer(150.0, kill_all)
        watchdog.start()
        t0 = time.monotonic()
        try:
            rep = run_on_cluster(_cluster_job(shot, "s"), client, chunk_size=2, chunk_timeout=6, on_result=on_result)
        finally:
            watchdog.cancel()
        took = time.monotonic() - t0
    finally:
        for p in stopped:  # the stopped worker cannot close: end it
            try:
                os.kill(p, signal.SIGKILL)
                os.kill(p, signal.SIGCONT)
            except ProcessLookupError:
                pass
        client.close()
        cluster.close()
    assert not hung.is_set(), "the run with a SIGSTOPped worker did not end within 150 s"
    assert stopped
    rows = _rows(rep)
    assert rep.exit_code == 0 and all(x["status"] == "ok" for x in rows), rows
    from clfx.files import remove_stale_temporaries

    remove_stale_temporaries(shot / "s")
    for p in (shot / "s").glob(".*clfx-tmp*"):  # the stopped worker's temporary, under a live pid until the end
        p.unlink()
    _assert_outputs_complete(shot / "s", rows, range(1, FRAMES + 1))
    assert rep.retried >= 1 and took < 300


def test_chunks_queued_for_ever_are_taken_back_and_the_job_sent_again():
    """The stall guard of a cluster run: a chunk no worker runs while nothing came back for twice
    --chunk-timeout (queued behind a stopped worker) is cancelled and waits for the job to be scattered to
    the healthy workers again; while results come in, or with a worker holding it, nothing happens."""
    import collections

    from clfx.cluster import _ClusterRun

    class Fut:
        key, cancelled = "chunk-1", False

        def cancel(self):
            self.cancelled = True

    class Client:
        def scheduler_info(self):
            return {"workers": {"tcp://127.0.0.1:1": {}}}

    run = object.__new__(_ClusterRun)
    fut = Fut()
    run.client, run.hung, run.pending, run.waiting, run.progress = Client(), set(), {fut: [1, 2]}, [], {}
    run.final, run.tries, run.retries, run.stop, run.retried = {}, collections.Counter(), 2, False, 0
    run.chunk_timeout, run.job_future, run.last_news = 6.0, "the job", 100.0
    run.check_stalled(110.0, set())  # 10 s of silence: not yet
    run.check_stalled(120.0, {"chunk-1"})  # a worker runs it: not stalled
    assert run.pending and not fut.cancelled and run.job_future == "the job"
    run.check_stalled(120.0, set())
    assert fut.cancelled and not run.pending and run.waiting == [[1, 2]] and run.job_future is None
    assert run.tries[1] == 1 and run.retried == 2
