"""Benchmarks (method: docs/benchmarks.md): per-pass device time as ratios to a same-run copy kernel, and CPU peers.

Every number is measured in one run on one device: device time from OpenCL profiling events (median, p90
over ``runs`` after a warm-up), wall time per frame including Python enqueue, compulsory bytes and GB/s,
``pass / copy`` of the same bytes (1.0 = at the memory-bandwidth limit), and on a CPU device
``peer / clfx`` for a vectorised NumPy version of the same operation (> 1 = clfx faster), which is also
checked against the clfx output. Run from the repository root: ``python -m tools.bench --help`` (the
NumPy peers of the screen-space passes are the test references in ``tests/reference/``).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import uuid

import numpy as np
import pyopencl as cl

if __package__ in (None, ""):
    sys.exit("tools/bench.py: run it from the repository root as: python -m tools.bench [options]")

from clfx import __version__  # noqa: E402 - after the guard above
from clfx.device import Runtime  # noqa: E402
from clfx.graph import RenderGraph  # noqa: E402
from clfx.passes import BlitPass, ComputeGrayscalePass, DemoScenePass, PostProcessPass  # noqa: E402
from clfx.settings import GraphicsSettings, SsaoMethod  # noqa: E402

SIZES = {"720p": (1280, 720), "1080p": (1920, 1080), "4k": (3840, 2160)}


def _stats(values: list[float]) -> tuple[float, float]:
    v = sorted(values)
    return statistics.median(v), v[min(len(v) - 1, int(round(0.9 * (len(v) - 1))))]


def _time_plan(plan, runs: int, inputs=None) -> dict:
    plan.execute(inputs)  # warm-up (kernel builds were done at compile)
    dev, wall = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        plan.execute(download=False)
        wall.append((time.perf_counter() - t0) * 1e3)
        dev.append(sum(plan.pass_times_ms().values()))
    med, p90 = _stats(dev)
    return {"device_ms_median": med, "device_ms_p90": p90, "wall_ms_median": statistics.median(wall)}


def _copy_ms(rt: Runtime, nbytes: int, runs: int) -> float:
    """Median device time of a float4 copy that reads and writes nbytes/2 each (nbytes moved in total)."""
    n = max(1, nbytes // 32)
    src, dst = rt.buffer(n * 16, "copy src"), rt.buffer(n * 16, "copy dst")
    k = rt.kernel("copy.cl", "copy_float4")
    k.set_args(src, dst, np.int32(n))
    gsize = (-(-n // 256) * 256,)
    cl.enqueue_nd_range_kernel(rt.queue, k, gsize, (256,)).wait()
    times = []
    for _ in range(runs):
        ev = cl.enqueue_nd_range_kernel(rt.queue, k, gsize, (256,))
        ev.wait()
        times.append((ev.profile.end - ev.profile.start) * 1e-6)
    return statistics.median(times)


def _np_postprocess(c: np.ndarray, out: np.ndarray) -> np.ndarray:
    """What a NumPy user writes: Aces (Narkowicz) + sRGB OETF, float32, in place where possible."""
    x = np.multiply(c[..., :3], 0.6, out=out[..., :3])
    num = x * (2.51 * x + 0.03)
    den = x * (2.43 * x + 0.59) + 0.14
    t = np.clip(num / den, 0.0, 1.0)
    enc = np.where(t <= 0.0031308, 12.92 * t, 1.055 * np.power(t, 1 / 2.4) - 0.055)
    out[..., :3] = enc
    out[..., 3] = c[..., 3]
    return out


def _np_grayscale(c: np.ndarray, out: np.ndarray) -> np.ndarray:
    l = np.dot(c[..., :3], np.array([0.2126, 0.7152, 0.0722], np.float32))
    out[..., 0] = l
    out[..., 1] = l
    out[..., 2] = l
    out[..., 3] = c[..., 3]
    return out


def _peer(fn, args, runs: int) -> float:
    fn(*args)
    times = []
    for _ in range(max(3, runs // 4)):
        t0 = time.perf_counter()
        fn(*args)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _with_copy_ratios(rt: Runtime, rows: list[dict], name: str, w: int, h: int, runs: int) -> list[dict]:
    """Add the size, the same-run copy time of each row's bytes, ``/copy`` and GB/s."""
    for row in rows:
        copy = _copy_ms(rt, row["bytes"], runs)
        row.update(size=name, width=w, height=h, copy_ms=copy, over_copy=row["device_ms_median"] / copy,
                   gbps=row["bytes"] / (row["device_ms_median"] * 1e6))
    return rows


def bench_size(rt: Runtime, name: str, w: int, h: int, runs: int) -> list[dict]:
    rows = []
    px = w * h
    settings = GraphicsSettings()
    settings.color_grading.dither = False
    settings.color_grading.gamma = None

    # the demo scene, also the input of the other rows
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    g.add_output("scene_color")
    plan = g.compile(rt, w, h)
    r = _time_plan(plan, runs)
    color = plan.execute()["scene_color"]
    rows.append({"pass": "DemoScenePass", "bytes": px * (16 + 4 + 16 + 4 + 4), **r})

    cases = [
        ("PostProcessPass", lambda: PostProcessPass(settings, dither_bits=0), px * 32, _np_postprocess, "scene_color"),
        ("BlitPass copy f32", lambda: BlitPass("scene_color", "output"), px * 32, None, "scene_color"),
        ("BlitPass half-res f16", lambda: BlitPass("scene_color", "output", scale=0.5, dtype="float16"),
         px * 16 + px // 4 * 8, None, "scene_color"),
        ("ComputeGrayscalePass", lambda: ComputeGrayscalePass("scene_color", "output"), px * 32, _np_grayscale,
         "scene_color"),
    ]
    for label, make, nbytes, peer, src in cases:
        g = RenderGraph()
        g.add_input(src)
        g.add_pass(make())
        g.add_output("output")
        plan = g.compile(rt, w, h)
        r = _time_plan(plan, runs, {src: color})
        out = plan.execute()["output"]
        row = {"pass": label, "bytes": nbytes, **r}
        if peer is not None and rt.info.type == "cpu":
            buf = np.empty((h, w, 4), np.float32)
            row["numpy_ms"] = _peer(peer, (color, buf), runs)
            row["numpy_over_clfx"] = row["numpy_ms"] / r["wall_ms_median"]
            row["numpy_max_abs_diff"] = float(np.abs(peer(color, buf) - out).max())
        rows.append(row)
    if rt.info.type == "cpu":
        try:
            import cv2

            row = next(x for x in rows if x["pass"] == "BlitPass half-res f16")
            row["cv2_resize_ms"] = _peer(lambda c: cv2.resize(c, ((w + 1) // 2, (h + 1) // 2),
                                                             interpolation=cv2.INTER_LINEAR), (color,), runs)
            row["cv2_over_clfx"] = row["cv2_resize_ms"] / row["wall_ms_median"]
        except ImportError:
            pass
    return _with_copy_ratios(rt, rows, name, w, h, runs)


def _np_references():
    """tests/reference/screen_space.py, the NumPy version of the same algorithms."""
    from tests.reference import screen_space

    return screen_space


def _demo_gbuffer(rt: Runtime, w: int, h: int) -> dict[str, np.ndarray]:
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    return g.compile(rt, w, h).execute()


def _pass_rows(rt: Runtime, w: int, h: int, inputs: dict, passes: list, outputs: tuple[str, ...],
               nbytes: dict[str, int], runs: int) -> tuple[list[dict], dict]:
    """One plan of ``passes`` on ``inputs``; per-pass device time (median, p90 over ``runs``) and the outputs."""
    g = RenderGraph()
    for n, a in inputs.items():
        g.add_input(n, channels=1 if a.ndim == 2 else a.shape[2])
    for p in passes:
        g.add_pass(p)
    for o in outputs:
        g.add_output(o)
    plan = g.compile(rt, w, h)
    plan.execute(inputs)
    per_pass: dict[str, list[float]] = {p.name: [] for p in passes}
    for _ in range(runs):
        plan.execute(download=False)
        for k, v in plan.pass_times_ms().items():
            per_pass[k].append(v)
    res = plan.execute()
    rows = []
    for p in passes:
        med, p90 = _stats(per_pass[p.name])
        rows.append({"pass": p.name, "bytes": nbytes[p.name], "device_ms_median": med, "device_ms_p90": p90,
                     "wall_ms_median": None})
    return rows, res


def bench_bloom_dof(rt: Runtime, name: str, w: int, h: int, runs: int) -> list[dict]:
    """BloomPass (6 mips) and DepthOfFieldPass (Medium, 10 px) on the demo G-buffer; on a CPU device with
    OpenCV, cost proxies with the same thread count: an INTER_AREA halving chain plus linear upsample-and-add
    for bloom, a 21x21 GaussianBlur for DoF."""
    from clfx.passes.bloom import BloomPass, bloom_levels
    from clfx.passes.dof import DepthOfFieldPass
    from clfx.settings import DepthOfField

    s = GraphicsSettings(bloom_enabled=True)
    s.depth_of_field = DepthOfField(enabled=True, focus_distance=4.0, focus_range=1.0, max_blur_radius=10.0)
    gb = _demo_gbuffer(rt, w, h)
    inputs = {"scene_color": gb["scene_color"], "depth": gb["depth"]}
    px = w * h
    levels = bloom_levels(w, h, s.bloom_mip_count)
    mip_bytes = sum(a * b for a, b in levels) * 16
    nbytes = {"BloomPass": px * 16 + 3 * mip_bytes, "DepthOfFieldPass": px * (4 + 4 + 4 + 16 + 16)}
    rows, _ = _pass_rows(rt, w, h, inputs, [DepthOfFieldPass(s), BloomPass(s)], ("scene_color", "bloom"), nbytes,
                         runs)
    if rt.info.type == "cpu":
        try:
            import cv2

            cv2.setNumThreads(rt.info.compute_units)
            color = np.ascontiguousarray(gb["scene_color"])

            def bloom_proxy():
                chain = [cv2.resize(color, levels[0], interpolation=cv2.INTER_AREA)]
                for lv in levels[1:]:
                    chain.append(cv2.resize(chain[-1], lv, interpolation=cv2.INTER_AREA))
                up = chain[-1]
                for k in range(len(chain) - 2, -1, -1):
                    up = chain[k] + cv2.resize(up, levels[k], interpolation=cv2.INTER_LINEAR)
                return up

            proxies = {"BloomPass": bloom_proxy, "DepthOfFieldPass": lambda: cv2.GaussianBlur(color, (21, 21), 5.0)}
            for row in rows:
                row["cv2_proxy_ms"] = _peer(proxies[row["pass"]], (), runs)
                row["cv2_over_clfx"] = row["cv2_proxy_ms"] / row["device_ms_median"]
        except ImportError:
            pass
    return _with_copy_ratios(rt, rows, name, w, h, runs)


def bench_display_passes(rt: Runtime, name: str, w: int, h: int, runs: int) -> list[dict]:
    """EffectsPass with the "retro" look plus chromatic aberration (sepia, scanlines, grain, vignette, 3 taps)
    and OutlinePass (2 px) on a display image of the demo scene; no CPU peer."""
    from clfx.passes.effects import EffectsPass
    from clfx.passes.outline import OutlinePass

    s = GraphicsSettings(outline_enabled=True)
    s.effects.look("retro")
    s.effects.chromatic_aberration = 2.0
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    g.add_pass(PostProcessPass(GraphicsSettings(), dither_bits=0))
    g.add_output("output")
    g.add_output("selection_mask")
    res = g.compile(rt, w, h).execute()
    px = w * h
    rows, _ = _pass_rows(rt, w, h, {"output": res["output"], "selection_mask": res["selection_mask"]},
                         [EffectsPass(s, image="output"), OutlinePass(s)], ("output",),
                         {"EffectsPass": px * 32, "OutlinePass": px * 36}, runs)
    return _with_copy_ratios(rt, rows, name, w, h, runs)


def bench_screen_space(rt: Runtime, name: str, w: int, h: int, runs: int, numpy_peers: bool) -> list[dict]:
    """SSAO, SSGI, SSR and their blurs on the demo G-buffer, at default settings (SSAO at full resolution).

    Device ms per pass from one plan; bytes are the pass's buffers (reads + writes) once. On a CPU device,
    with ``numpy_peers``, the NumPy reference of the same algorithm (one timed run: they take seconds) and
    ``cv2.bilateralFilter`` with the same kernel size and as many threads as the device has compute units.
    """
    from clfx.passes.bilateral import SsaoBlurPass, SsgiBlurPass, SsrBlurPass
    from clfx.passes.demo_scene import demo_camera
    from clfx.passes.ssao import SsaoPass, ssao_kernel
    from clfx.passes.ssgi import SsgiPass
    from clfx.passes.ssr import SsrPass

    settings = GraphicsSettings(ssao_enabled=True, ssgi_enabled=True, ssr_enabled=True)
    cam = demo_camera(w, h)
    gb = _demo_gbuffer(rt, w, h)
    passes = [SsaoPass(settings, cam), SsaoBlurPass(settings, cam), SsgiPass(settings, cam), SsgiBlurPass(settings),
              SsrPass(settings, cam), SsrBlurPass(settings)]
    px = w * h
    nbytes = {"SsaoPass": px * (4 + 16 + 2), "SsaoBlurPass": px * (2 + 4 + 16 + 2),
              "SsgiPass": px * (16 + 4 + 16) + px // 4 * 16, "SsgiBlurPass": px // 4 * 32 + px * 20,
              "SsrPass": px * (16 + 4 + 16 + 16), "SsrBlurPass": px * (16 + 4 + 16 + 16)}
    rows, res = _pass_rows(rt, w, h, gb, passes, ("ssao_raw", "ssao", "ssgi_raw", "ssgi", "ssr_raw", "ssr"),
                           nbytes, runs)
    hemi = GraphicsSettings(ssao_enabled=True, ssao_method=SsaoMethod.Hemisphere)
    hrows, _ = _pass_rows(rt, w, h, gb, [SsaoPass(hemi, cam, name="SsaoPass:hemisphere")], ("ssao_raw",),
                          {"SsaoPass:hemisphere": nbytes["SsaoPass"]}, runs)
    rows[1:1] = hrows  # beside the default (GTAO) SsaoPass row
    if rt.info.type == "cpu" and numpy_peers:
        ref = _np_references()
        k = (cam.fx, cam.fy, cam.cx, cam.cy)
        d, n, c = gb["depth"], gb["normals"], gb["scene_color"]
        s = settings
        peers = {}
        if ref is not None:
            peers = {
                "SsaoPass": (lambda: ref.gtao_bitmask(d, n, k, s.ssao_radius, s.ssao_thickness, s.ssao_slices,
                                                      s.ssao_steps, s.ssao_intensity, s.background_depth,
                                                      s.noise_seed))
                if s.ssao_method is SsaoMethod.Bitmask else
                (lambda: ref.gtao(d, n, k, s.ssao_radius, s.ssao_falloff, s.ssao_thickness, s.ssao_slices,
                                  s.ssao_steps, s.ssao_intensity, s.background_depth, s.noise_seed)),
                "SsaoPass:hemisphere": lambda: ref.ssao(d, n, k, ssao_kernel(hemi.ssao_sample_count), hemi.ssao_radius,
                                                        hemi.ssao_bias, hemi.ssao_intensity, hemi.background_depth,
                                                        hemi.noise_seed),
                "SsaoBlurPass": lambda: ref.bilateral(res["ssao_raw"].astype(np.float32), d, n, s.ssao_blur_radius),
                "SsgiPass": lambda: ref.ssgi(c, d, n, k, s.ssgi_radius, s.ssgi_thickness, s.ssgi_ray_count,
                                             s.ssgi_max_steps, s.background_depth, s.noise_seed),
                "SsrPass": lambda: ref.ssr(c, d, n, k, s.ssr_max_steps, s.ssr_stride, s.ssr_max_distance,
                                           s.ssr_thickness, s.ssr_fade_start, s.ssr_fade_end, s.background_depth),
            }
        for row in rows:
            fn = peers.get(row["pass"])
            if fn is not None:
                t0 = time.perf_counter()
                fn()
                row["numpy_ms"] = (time.perf_counter() - t0) * 1e3
                row["numpy_over_clfx"] = row["numpy_ms"] / row["device_ms_median"]
        try:
            import cv2

            cv2.setNumThreads(rt.info.compute_units)
            blur_src = {"SsaoBlurPass": (res["ssao_raw"].astype(np.float32), s.ssao_blur_radius),
                        "SsgiBlurPass": (np.ascontiguousarray(res["ssgi_raw"][..., :3]), 2),
                        "SsrBlurPass": (np.ascontiguousarray(res["ssr_raw"][..., :3]), 3)}
            for row in rows:
                if row["pass"] in blur_src:
                    img, r = blur_src[row["pass"]]
                    row["cv2_bilateral_ms"] = _peer(lambda: cv2.bilateralFilter(img, 2 * r + 1, 0.1, max(r / 2, 0.5)),
                                                    (), runs)
                    row["cv2_over_clfx"] = row["cv2_bilateral_ms"] / row["device_ms_median"]
        except ImportError:
            pass
    return _with_copy_ratios(rt, rows, name, w, h, runs)


def bench_pipeline(device: str | None, w: int, h: int, frames: int = 24, io_threads: int = 2,
                   out_ext: str = ".png", streams: int | None = None) -> dict:
    """Frames per second of ``clfx process`` on a sequence (EXR in: RGBA + Z + normals; 8-bit PNG out) with the
    default chain (PostProcess: compute cheaper than I/O), against decode+encode alone on the same threads and
    against a serial decode -> process -> encode loop. The goal: pipeline >= 0.9 x I/O-only."""
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    from clfx.batch import BatchRunner
    from clfx.job import Job
    from clfx.io import read_frame, write_image
    from clfx.pipeline import FrameProcessor

    rt = Runtime.create(device)
    gb = _demo_gbuffer(rt, w, h)
    settings = GraphicsSettings()
    with tempfile.TemporaryDirectory(prefix="clfx-bench-") as tmp:
        src = os.path.join(tmp, "in.%04d.exr")
        px = np.concatenate([gb["scene_color"], np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])[..., None],
                             gb["normals"][..., :3]], axis=-1)
        names = ("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z")
        for f in range(1, frames + 1):
            write_image(src % f, px, "float", channel_names=names)
        frame_list = list(range(1, frames + 1))

        def io_only(f: int) -> None:
            fr = read_frame([src % f])
            write_image(os.path.join(tmp, f"io.{f:04d}{out_ext}"), np.clip(fr.color, 0, 1), 8)

        with ThreadPoolExecutor(io_threads) as ex:
            list(ex.map(io_only, frame_list[:2]))  # warm-up
            t0 = time.perf_counter()
            list(ex.map(io_only, frame_list))
            io_s = time.perf_counter() - t0

        proc = FrameProcessor(rt, settings)
        proc.process(read_frame([src % 1]).graph_inputs())  # compile once
        t0 = time.perf_counter()
        for f in frame_list:
            r = proc.process(read_frame([src % f]).graph_inputs(), frame=f)
            write_image(os.path.join(tmp, f"serial.{f:04d}{out_ext}"), r.image, 8)
        serial_s = time.perf_counter() - t0

        job = Job(inputs=[src], output=os.path.join(tmp, f"out.%04d{out_ext}"), frames=frame_list,
                  settings=settings, bits=8, devices=(device,), io_threads=io_threads, streams=streams)
        BatchRunner(Job(inputs=[src], output=os.path.join(tmp, f"warm.%04d{out_ext}"), frames=frame_list[:2],
                        settings=settings, bits=8, devices=(device,), io_threads=io_threads)).run()
        report = BatchRunner(job).run()
        if report.count("ok") != frames:
            raise RuntimeError(f"pipeline bench: {report.count('failed')} frames failed")
    return {"frames": frames, "size": f"{w}x{h}", "io_threads": io_threads, "io_only_fps": frames / io_s,
            "serial_fps": frames / serial_s, "pipeline_fps": report.fps,
            "pipeline_over_io": report.fps / (frames / io_s), "device": rt.info.short()}


def bench_overheads(rt: Runtime) -> dict:
    """Cold build (fresh program text, so no cache hits), warm build (same text, new context), launch cost."""
    nonce = f"-DCLFX_BENCH_NONCE={uuid.uuid4().int % 10**9}"
    t0 = time.perf_counter()
    rt.program("postprocess.cl", ("-DSCENE_CH=4", "-DSCENE_HALF=0", "-DOUT_CH=4", "-DOUT_HALF=0", nonce))
    cold = time.perf_counter() - t0
    rt2 = Runtime(rt.device, rt.info)
    t0 = time.perf_counter()
    rt2.program("postprocess.cl", ("-DSCENE_CH=4", "-DSCENE_HALF=0", "-DOUT_CH=4", "-DOUT_HALF=0", nonce))
    warm = time.perf_counter() - t0
    k = rt.kernel("copy.cl", "copy_float4")
    b = rt.buffer(64, "launch")
    k.set_args(b, b, np.int32(0))
    cl.enqueue_nd_range_kernel(rt.queue, k, (1,), None).wait()
    n = 200
    t0 = time.perf_counter()
    for _ in range(n):
        cl.enqueue_nd_range_kernel(rt.queue, k, (1,), None)
    rt.queue.finish()
    launch = (time.perf_counter() - t0) / n * 1e6
    return {"cold_build_s": cold, "warm_build_s": warm, "launch_overhead_us": launch}


def bench_memory(rt: Runtime, w: int, h: int) -> dict:
    from clfx.passes.configure import configure_render_graph

    g = RenderGraph()
    configure_render_graph(g, GraphicsSettings(), source="demo")
    g.add_pass(ComputeGrayscalePass("output", "grey"))
    g.add_output("grey")
    plan = g.compile(rt, w, h).plan
    return {"transient_bytes_aliased": plan.transient_bytes, "transient_bytes_unaliased": plan.transient_bytes_unaliased}


def high_chain_settings() -> GraphicsSettings:
    """The full High chain of the speed goals: quality high, SSAO (default method), SSGI, SSR, bloom, DoF and
    PostProcess with every blur; no effects, outline or dither (they are per-pixel passes timed on their own)."""
    s = GraphicsSettings()
    s.ssgi_enabled = s.ssr_enabled = True
    s.depth_of_field.enabled = True
    s.set_quality_high()
    s.color_grading.dither = False
    return s


def chain_pass_bytes(plan) -> dict[str, int]:
    """Compulsory bytes of each pass: every resource version it reads plus every one it writes, once each."""
    out: dict[str, int] = {}
    for v in plan.versions.values():
        users = set(v.readers) | ({v.producer} if v.producer is not None else set())
        for k in users:
            name = plan.passes[k].name
            out[name] = out.get(name, 0) + v.desc.nbytes
    return out


def bench_chain(rt: Runtime, name: str, w: int, h: int, runs: int) -> dict:
    """The whole configured High chain on the demo G-buffer (the scene itself not timed): per pass device time,
    the same-run copy of its compulsory bytes, and the chain's total; memory with and without aliasing."""
    from clfx.passes.configure import configure_render_graph
    from clfx.passes.demo_scene import demo_camera

    gb = _demo_gbuffer(rt, w, h)
    g = RenderGraph()
    for n, a in gb.items():
        g.add_input(n, channels=1 if a.ndim == 2 else a.shape[2])
    configure_render_graph(g, high_chain_settings(), source="inputs", camera=demo_camera(w, h), dither_bits=0)
    t0 = time.perf_counter()
    plan = g.compile(rt, w, h)
    bind_s = time.perf_counter() - t0
    plan.execute(gb)
    per_pass: dict[str, list[float]] = {}
    totals = []
    for _ in range(runs):
        plan.execute(download=False)
        t = plan.pass_times_ms()
        totals.append(sum(t.values()))
        for k, v in t.items():
            per_pass.setdefault(k, []).append(v)
    nbytes = chain_pass_bytes(plan.plan)
    rows = []
    for k, vals in per_pass.items():
        med, p90 = _stats(vals)
        copy = _copy_ms(rt, nbytes[k], runs)
        rows.append({"size": name, "pass": k, "bytes": nbytes[k], "device_ms_median": med, "device_ms_p90": p90,
                     "copy_ms": copy, "over_copy": med / copy if copy > 0 else None})
    med, p90 = _stats(totals)
    return {"size": name, "width": w, "height": h, "rows": rows, "chain_ms_median": med, "chain_ms_p90": p90,
            "bind_s": bind_s, "transient_bytes_aliased": plan.plan.transient_bytes,
            "transient_bytes_unaliased": plan.plan.transient_bytes_unaliased, "total_bytes": plan.plan.total_bytes}


_STARTUP_CHILD = """
import sys, time
t0 = time.perf_counter()
from clfx.device import Runtime
from clfx.pipeline import FrameProcessor
from tools.bench import high_chain_settings
rt = Runtime.create(sys.argv[1] or None)
FrameProcessor(rt, high_chain_settings(), dither_bits=8).demo(int(sys.argv[2]), int(sys.argv[3]))
print(time.perf_counter() - t0, rt.build_count, rt.cache_hits)
"""


def bench_startup(device: str | None, w: int, h: int) -> dict:
    """First frame of the High chain in a fresh process: cold (empty clfx and PoCL caches) and warm (the same
    caches again). Seconds from the process's first import of clfx to the finished frame."""
    import subprocess
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, CLFX_CACHE_DIR=str(Path(tmp) / "clfx"), POCL_CACHE_DIR=str(Path(tmp) / "pocl"),
                   PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        env.pop("CLFX_NO_CACHE", None)
        for label in ("cold", "warm"):
            r = subprocess.run([sys.executable, "-c", _STARTUP_CHILD, device or "", str(w), str(h)], env=env,
                               cwd=root, capture_output=True, text=True, timeout=600)
            if r.returncode:
                raise RuntimeError(f"startup child failed: {r.stderr.strip().splitlines()[-1:]}")
            secs, builds, hits = r.stdout.split()
            out[label] = {"seconds": float(secs), "builds": int(builds), "cache_hits": int(hits)}
    return out


def kernel_hash() -> str:
    import hashlib
    from pathlib import Path

    h = hashlib.sha256()
    for f in sorted((Path(__file__).resolve().parent.parent / "clfx" / "kernels").glob("*")):
        if f.suffix in (".cl", ".h"):
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def environment(rt: Runtime) -> dict:
    import importlib.metadata as md

    pkgs = {}
    for p in ("numpy", "pyopencl", "OpenImageIO", "pocl-binary-distribution", "opencv-python-headless"):
        try:
            pkgs[p] = md.version(p)
        except md.PackageNotFoundError:
            pass
    return {"clfx": __version__, "platform": rt.info.platform_name.strip(),
            "platform_version": rt.info.platform_version.strip(), "device": rt.info.name.strip(),
            "device_version": rt.info.version.strip(), "driver": rt.info.driver_version.strip(),
            "compute_units": rt.info.compute_units, "cpu": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(), "python": sys.version.split()[0], "packages": pkgs}


def bench_temporal(rt: Runtime, w: int, h: int, frames: int = 16) -> dict:
    """Temporal accumulation's device time: the demo scene through a FrameSequence on a moving camera (5 cm
    dolly and 3 cm pan a frame), SSAO and SSGI on, each frame alone (temporal off), alone at 4x the samples,
    accumulated (temporal on), and accumulated at a quarter of the samples a frame (temporal.split 4), the four
    interleaved frame by frame: per-pass medians over the frames after
    the window has filled (the passes' cost does not depend on the frame otherwise), and the ratios to the
    single frame."""
    from clfx.pipeline import FrameProcessor
    from tools.make_demo_sequence import shot_camera

    out = {"size": [w, h], "frames": frames, "runs": {}}
    runs = {}
    for name, temporal, samples, split in (("single", False, 1, 1), ("temporal", True, 1, 1),
                                           ("single 4x", False, 4, 1), ("temporal 1/4", True, 1, 4)):
        s = GraphicsSettings()
        s.ssao_enabled = s.ssgi_enabled = True
        s.ssao_slices *= samples
        s.ssgi_ray_count *= samples
        s.temporal.enabled = temporal
        s.temporal.split = split
        runs[name] = (FrameProcessor(rt, s, dither_bits=0).sequence(()), [])
    for f in range(1, frames + 1):  # the three runs frame by frame, interleaved: the machine's drift is shared
        for seq, times in runs.values():
            times.append(seq.demo(w, h, f, camera=shot_camera(f, w, h, pan=0.03)).pass_times_ms)
    first = min(GraphicsSettings().temporal.frames + 1, frames - 1)
    for name, (seq, times) in runs.items():
        out["runs"][name] = {p: statistics.median(t.get(p, 0.0) for t in times[first:]) for p in times[-1]}
    single, temporal = out["runs"]["single"], out["runs"]["temporal"]

    def group(run, prefix):
        return sum(v for p, v in run.items() if p.startswith(prefix))

    out["ratios"] = {"ssao": group(temporal, "Ssao") / group(single, "Ssao"),
                     "ssgi": group(temporal, "Ssgi") / group(single, "Ssgi"),
                     "ssao+ssgi": (group(temporal, "Ssao") + group(temporal, "Ssgi")) /
                                  (group(single, "Ssao") + group(single, "Ssgi")),
                     "chain": sum(temporal.values()) / sum(single.values()),
                     "single 4x chain": sum(out["runs"]["single 4x"].values()) / sum(single.values()),
                     "temporal 1/4 chain": sum(out["runs"]["temporal 1/4"].values()) / sum(single.values())}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default=None, help="OpenCL device selector (see clfx devices)")
    ap.add_argument("--sizes", default="720p,1080p,4k", help="comma list of 720p,1080p,4k or WxH")
    ap.add_argument("--runs", type=int, default=20, help="timed runs per row (median and p90)")
    ap.add_argument("--smoke", action="store_true", help="tiny size and 3 runs: checks the tool works (CI)")
    ap.add_argument("--json", default=None, help="also write the numbers as JSON to this file")
    ap.add_argument("--pipeline", default=None, metavar="WxH",
                    help="also time clfx process on a 24-frame sequence of this size (pipeline vs I/O-only fps)")
    ap.add_argument("--numpy-max-pixels", type=int, default=1280 * 720,
                    help="run the (slow) NumPy screen-space peers only up to this many pixels")
    ap.add_argument("--chain", action="store_true",
                    help="time the whole High chain per pass with its copy baseline and write JSON to docs/bench/")
    ap.add_argument("--out-dir", default="docs/bench", help="where --chain writes its JSON")
    ap.add_argument("--temporal", default=None, metavar="WxH",
                    help="time temporal accumulation instead: a moving shot of this size, each frame alone, alone at "
                    "4x the samples, and accumulated (per-pass device time and ratios)")
    a = ap.parse_args(argv)
    rt = Runtime.create(a.device)
    if a.chain:
        return main_chain(rt, a)
    if a.temporal:
        tw, th = (int(v) for v in a.temporal.lower().split("x"))
        r = bench_temporal(rt, tw, th, frames=10 if a.smoke else 16)
        passes = list(r["runs"]["temporal"])
        print(f"clfx bench --temporal on {rt.info.short()}, {tw}x{th}, {r['frames']} frames (device ms, median)")
        print(f"{'pass':22s}" + "".join(f"{n:>14s}" for n in r["runs"]))
        for p in passes:
            print(f"{p:22s}" + "".join(f"{run.get(p, 0.0):14.2f}" for run in r["runs"].values()))
        print(f"{'chain':22s}" + "".join(f"{sum(run.values()):14.2f}" for run in r["runs"].values()))
        print("temporal / single: " + ", ".join(f"{k} {v:.2f}x" for k, v in r["ratios"].items()))
        if a.json:
            with open(a.json, "w") as fh:
                json.dump({"environment": environment(rt), "temporal": r}, fh, indent=2)
        return 0
    sizes = [("smoke", (64, 36))] if a.smoke else [
        (s, SIZES[s] if s in SIZES else tuple(int(v) for v in s.split("x"))) for s in a.sizes.split(",")]
    runs = 3 if a.smoke else max(1, a.runs)  # what --runs says (default 20); printed with the results
    rows = []
    for name, (w, h) in sizes:
        rows += bench_size(rt, name, w, h, runs)
        rows += bench_screen_space(rt, name, w, h, runs, w * h <= a.numpy_max_pixels)
        rows += bench_bloom_dof(rt, name, w, h, runs)
        rows += bench_display_passes(rt, name, w, h, runs)
    over = bench_overheads(rt)
    mem = bench_memory(rt, *sizes[-1][1])
    env = environment(rt)
    print(f"clfx bench on {rt.info.short()}  ({runs} runs per row; device ms from profiling events)")
    hdr = (f"{'size':7s} {'pass':24s} {'dev ms':>9s} {'p90':>9s} {'wall ms':>9s} {'GB/s':>8s} {'copy ms':>9s} "
           f"{'/copy':>7s} {'numpy/clfx':>10s} {'cv2/clfx':>9s}")
    print(hdr)
    fmt = lambda v, spec: "" if v is None else format(v, spec)  # noqa: E731
    for r in rows:
        print(f"{r['size']:7s} {r['pass']:24s} {r['device_ms_median']:9.3f} {r['device_ms_p90']:9.3f} "
              f"{fmt(r['wall_ms_median'], '9.3f'):>9s} {r['gbps']:8.1f} {r['copy_ms']:9.3f} {r['over_copy']:7.2f} "
              f"{fmt(r.get('numpy_over_clfx'), '10.2f'):>10s} {fmt(r.get('cv2_over_clfx'), '9.2f'):>9s}")
    print("numpy/clfx and cv2/clfx > 1: clfx is faster (same device threads); screen-space rows compare device time")
    print(f"cold build (postprocess.cl) {over['cold_build_s']:.3f} s; warm {over['warm_build_s']:.3f} s; "
          f"launch overhead {over['launch_overhead_us']:.1f} us/kernel")
    print(f"transient memory (default chain + grey, {sizes[-1][1][0]}x{sizes[-1][1][1]}): "
          f"{mem['transient_bytes_aliased'] / 2**20:.2f} MiB aliased, {mem['transient_bytes_unaliased'] / 2**20:.2f} MiB without")
    pipe = None
    if a.pipeline or a.smoke:
        pw, ph = (64, 36) if a.smoke and not a.pipeline else (int(v) for v in a.pipeline.lower().split("x"))
        pipe = bench_pipeline(a.device, pw, ph, frames=6 if a.smoke else 24)
        print(f"pipeline ({pipe['frames']} frames {pipe['size']}, EXR -> 8-bit PNG, {pipe['io_threads']} I/O threads): "
              f"{pipe['pipeline_fps']:.1f} fps; decode+encode only {pipe['io_only_fps']:.1f} fps; serial "
              f"{pipe['serial_fps']:.1f} fps; pipeline / I/O-only = {pipe['pipeline_over_io']:.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"environment": env, "rows": rows, "overheads": over, "memory": mem, "runs": runs,
                       "pipeline": pipe}, fh, indent=2)
    return 0


def main_chain(rt: Runtime, a) -> int:
    sizes = [("smoke", (64, 36))] if a.smoke else [
        (s, SIZES[s] if s in SIZES else tuple(int(v) for v in s.split("x"))) for s in a.sizes.split(",")]
    runs = 3 if a.smoke else max(1, a.runs)  # what --runs says (default 20); printed with the results
    env = dict(environment(rt), kernel_hash=kernel_hash())
    print(f"clfx bench --chain on {rt.info.short()} ({runs} runs; device ms from profiling events; High chain: "
          f"GTAO, SSGI, SSR, bloom, DoF, PostProcess and their blurs, on the demo G-buffer)")
    results = []
    for name, (w, h) in sizes:
        r = bench_chain(rt, name, w, h, runs)
        results.append(r)
        print(f"{'size':7s} {'pass':20s} {'dev ms':>9s} {'p90':>9s} {'MiB':>8s} {'copy ms':>9s} {'/copy':>7s}")
        for row in r["rows"]:
            print(f"{name:7s} {row['pass']:20s} {row['device_ms_median']:9.3f} {row['device_ms_p90']:9.3f} "
                  f"{row['bytes'] / 2**20:8.1f} {row['copy_ms']:9.3f} {row['over_copy']:7.2f}")
        print(f"{name:7s} {'chain':20s} {r['chain_ms_median']:9.3f} {r['chain_ms_p90']:9.3f}   bind {r['bind_s']:.2f} s; "
              f"transient {r['transient_bytes_aliased'] / 2**20:.1f} MiB aliased, "
              f"{r['transient_bytes_unaliased'] / 2**20:.1f} MiB without "
              f"({r['transient_bytes_aliased'] / max(r['transient_bytes_unaliased'], 1):.2f}x)")
    w0, h0 = sizes[0][1]
    startup = bench_startup(a.device, w0, h0)
    print(f"first frame of the chain at {w0}x{h0} in a fresh process: cold {startup['cold']['seconds']:.2f} s "
          f"({startup['cold']['builds']} builds), warm {startup['warm']['seconds']:.2f} s "
          f"({startup['warm']['cache_hits']} programs from the cache, {startup['warm']['builds']} builds)")
    for r in results:
        r["startup"] = startup if r["size"] == sizes[0][0] else None
    if not a.smoke:
        from pathlib import Path

        out = Path(a.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        dev = "".join(c if c.isalnum() else "-" for c in rt.info.name.strip().lower()).strip("-")[:40]
        path = out / f"chain-{dev}-{time.strftime('%Y%m%d')}.json"
        path.write_text(json.dumps({"environment": env, "runs": runs, "chain": results}, indent=1))
        print(f"wrote {path}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"environment": env, "runs": runs, "chain": results}, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
