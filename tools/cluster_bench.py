"""Frames per second of a shot run locally and on Dask LocalClusters, and the per-chunk overhead.

    python -m tools.cluster_bench [--frames 48] [--size 640x360] [--workers 1,2] [--json out.json]

The shot is the demo G-buffer (colour, depth, normals) written as EXR frames, processed with SSAO, bloom and
DoF into half-float EXR. Rows: a local run (``BatchRunner``, the same threads), then a LocalCluster of N worker
processes on 127.0.0.1 (its start-up timed apart), each with the default chunk size. Overheads: the round
trip of an empty task, and the cost a chunk adds (opening the device and binding the plan once) from the
same frames run in chunks of 1 and in one chunk.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clfx.batch import BatchRunner  # noqa: E402
from clfx.job import Job  # noqa: E402
from clfx.camera import Camera  # noqa: E402
from clfx.settings import GraphicsSettings  # noqa: E402


def write_shot(folder: Path, n: int, w: int, h: int) -> str:
    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.io import write_image
    from clfx.passes.demo_scene import DemoScenePass

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for o in ("scene_color", "depth", "normals"):
        g.add_output(o)
    gb = g.compile(Runtime.create("cpu"), w, h).execute()
    import numpy as np

    for f in range(1, n + 1):
        c = gb["scene_color"].copy()
        c[..., :3] *= 1.0 + 0.01 * f
        px = np.concatenate([c, gb["depth"][..., None], gb["normals"][..., :3]], axis=-1)
        write_image(folder / f"shot.{f:04d}.exr", px, "half",
                    channel_names=("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z"))
    return str(folder / "shot.%04d.exr")


def make_job(src: str, out: Path, n: int, w: int, h: int) -> Job:
    s = GraphicsSettings()
    s.ssao_enabled = s.bloom_enabled = s.depth_of_field.enabled = True
    out.mkdir(parents=True, exist_ok=True)
    return Job(inputs=[src], output=str(out / "o.%04d.exr"), frames=list(range(1, n + 1)), settings=s, bits="half",
               camera=Camera.from_fov(w, h, 50.0), metadata={"Software": "clfx cluster_bench"})


def main(argv: list[str] | None = None) -> int:
    from clfx.cluster import open_client, run_on_cluster

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    rows, res = [], {}
    with tempfile.TemporaryDirectory(prefix="clfx-cluster-bench-") as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        src = write_shot(tmp / "in", a.frames, w, h)
        rep = BatchRunner(make_job(src, tmp / "warm", 2, w, h)).run()  # builds the programs into the disk cache
        rep = BatchRunner(make_job(src, tmp / "local", a.frames, w, h)).run()
        ok = [r for r in rep.results if r.status == "ok"]
        per_frame = {k: statistics.median(getattr(r, k) for r in ok) for k in ("decode_ms", "process_ms", "encode_ms")}
        rows.append({"run": "local (BatchRunner)", "fps": rep.fps, "seconds": rep.seconds,
                     "setup_s": rep.setup_seconds, **per_frame})
        for n in (int(v) for v in a.workers.split(",")):
            t0 = time.perf_counter()
            client, cluster = open_client(local_workers=n)
            start = time.perf_counter() - t0
            try:
                rep = run_on_cluster(make_job(src, tmp / f"c{n}", a.frames, w, h), client)
                rows.append({"run": f"LocalCluster of {n}", "fps": rep.fps, "seconds": rep.seconds,
                             "cluster_start_s": start, "chunks": rep.chunks, "chunk_size": rep.chunk_size})
                if n == 1:  # overheads, on one worker
                    trips = []
                    for _ in range(20):
                        t = time.perf_counter()
                        client.submit(sum, [1, 2], pure=False).result()
                        trips.append(time.perf_counter() - t)
                    k = min(12, a.frames)
                    t1 = run_on_cluster(make_job(src, tmp / "k1", k, w, h), client, chunk_size=1).seconds
                    tk = run_on_cluster(make_job(src, tmp / "kk", k, w, h), client, chunk_size=k).seconds
                    res["overhead"] = {"empty_task_round_trip_ms": 1e3 * statistics.median(trips),
                                       "per_chunk_ms": 1e3 * (t1 - tk) / (k - 1), "frames": k,
                                       "chunks_of_1_s": t1, "one_chunk_s": tk}
            finally:
                client.close()
                cluster.close()
    res["rows"] = rows
    res["shot"] = {"frames": a.frames, "size": a.size, "passes": "SSAO (GTAO), bloom, DoF; EXR half in and out"}
    print(f"{a.frames} frames {a.size}, SSAO + bloom + DoF, EXR half in/out")
    for r in rows:
        extra = f", cluster start {r['cluster_start_s']:.2f} s, {r['chunks']} chunks of {r['chunk_size']}" \
            if "chunks" in r else f", per frame decode {r['decode_ms']:.1f} / process {r['process_ms']:.1f} / " \
                                  f"encode {r['encode_ms']:.1f} ms"
        print(f"  {r['run']:22s} {r['fps']:6.2f} fps ({r['seconds']:.2f} s{extra})")
    if "overhead" in res:
        o = res["overhead"]
        print(f"  empty task round trip {o['empty_task_round_trip_ms']:.1f} ms; a chunk adds {o['per_chunk_ms']:.0f} ms "
              f"({o['frames']} frames in chunks of 1: {o['chunks_of_1_s']:.2f} s, in one chunk: {o['one_chunk_s']:.2f} s)")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
