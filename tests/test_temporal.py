"""Temporal accumulation (clfx/temporal.py, temporal.cl, FrameSequence, the batch runner's shot path): the kernel
against its NumPy reference, the host's history rules, chunk identity and bad shots."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.pipeline import FrameProcessor
from clfx.settings import GraphicsSettings
from clfx.temporal import R2_STEP, History, frame_offset, run_order
from tests.reference.temporal import temporal_accumulate

ROOT = Path(__file__).resolve().parent.parent
W, H = 96, 54


def _settings(temporal=True, **kw) -> GraphicsSettings:
    s = GraphicsSettings()
    kw.setdefault("weights", "tapered")  # (the references below take the tapered weights)
    s.ssao_enabled = s.ssgi_enabled = True
    s.temporal.enabled = temporal
    s.color_grading.dither = False
    for k, v in kw.items():
        setattr(s.temporal, k, v)
    return s


def _camera(f: int, w: int = W, h: int = H) -> Camera:
    x = 0.05 * f  # a pan and a dolly: every pixel moves, some by more than one pixel a frame
    return Camera.look_at(w, h, 50.0, eye=(x, 1.5, 5.5 - 0.08 * f), target=(x, 0.9, -4.0))


#: the tapered weights of a window of 3: (W + 1 - age) / (W + 1)
TAPER = (0.75, 0.5, 0.25)
CAPTURE = ("ssao@1", "ssao", "ssgi@1", "ssgi", "depth", "normals")


def _gbuf(cam, c):
    return (c["depth"], c["normals"], cam.world_to_view, (cam.fx, cam.fy, cam.cx, cam.cy))


@pytest.mark.parametrize("clip", [0.0, 1.5])
def test_accumulation_matches_the_numpy_reference(runtime, clip):
    """Each frame's accumulated SSAO (full res, 1 ch half) and SSGI (half res, 4 ch) against temporal_accumulate
    over the same window of raw results (bilinear history; with variance clipping or not), on a moving camera;
    and the history grows to the window."""
    s = _settings(frames=3, clip=clip)
    seq = FrameProcessor(runtime, s, dither_bits=0).sequence(())
    done = {}
    cos_tol = math.cos(math.radians(s.temporal.normal_tolerance))
    for f in range(1, 6):
        cam = _camera(f)
        window = list(reversed(seq.history.entries[-3:]))
        c = seq.demo(W, H, f, camera=cam, capture=CAPTURE).intermediates
        done[f] = (cam, c)
        assert [e.frame for e in window] == list(range(f - 1, max(0, f - 4), -1))
        for raw, acc, tol in (("ssao@1", "ssao", 1e-3), ("ssgi@1", "ssgi", 2e-3)):
            hist = [(done[e.frame][1][raw],) + _gbuf(done[e.frame][0], done[e.frame][1]) for e in window]
            want, n = temporal_accumulate(c[raw], c["depth"], c["normals"], (cam.fx, cam.fy, cam.cx, cam.cy),
                                          cam.world_to_view, hist, s.temporal.depth_tolerance, cos_tol,
                                          weights=True, taper=TAPER, clip=s.temporal.clip)
            got = c[acc].astype(np.float64)
            err = np.abs(got - want)
            scale = np.maximum(np.abs(want), 1.0)
            # half output (AO) / float32 (GI); a pixel whose nearest earlier pixel or test sits on an edge in
            # float32 against float64 may take another sample: at most 0.5 % of the pixels
            assert np.mean(err > tol * scale) <= 0.005, (f, raw, float(err.max()))
            if f > 1:
                assert n[c["depth"][::c["depth"].shape[0] // n.shape[0], ::c["depth"].shape[1] // n.shape[1]]
                         < 1e9].mean() > 1.0 + 0.8 * min(f - 1, 3)  # most pixels average nearly every frame


def test_still_frames_average_their_raw_results_and_noise_turns(runtime):
    """Three identical frames: without temporal accumulation three identical outputs (as before); with it each
    frame's raw noise differs and the third frame's result is the mean of the three raw results."""
    cam = _camera(0)
    off = FrameProcessor(runtime, _settings(False), dither_bits=0).sequence(())
    outs = [off.demo(W, H, f, camera=cam, capture=("ssao",)).intermediates["ssao"] for f in (1, 2, 3)]
    assert all(np.array_equal(outs[0], o) for o in outs[1:])
    for weights in ("box", "tapered"):
        # (variance clipping off: the plain weighted mean; test_variance_clipping_... has it on)
        on = FrameProcessor(runtime, _settings(weights=weights, clip=0.0), dither_bits=0).sequence(())
        raws = []
        for f in (1, 2, 3):
            c = on.demo(W, H, f, camera=cam, capture=("ssao@1", "ssao")).intermediates
            raws.append(c["ssao@1"].astype(np.float64))
        assert not np.array_equal(raws[0], raws[1]) and not np.array_equal(raws[1], raws[2])
        w = [1.0, 1.0, 1.0] if weights == "box" else [6 / 8, 7 / 8, 1.0]  # window 7: (8 - age) / 8
        want = sum(wk * r for wk, r in zip(w, raws)) / sum(w)
        np.testing.assert_allclose(c["ssao"].astype(np.float64), want, atol=5e-4)
    # and the average is less noisy than one frame: closer to the estimator's own converged result (the mean over
    # 16 noise seeds of single frames)
    conv = []
    for seed in range(1, 17):
        one = _settings(False)
        one.noise_seed = seed
        conv.append(FrameProcessor(runtime, one, dither_bits=0).demo(W, H, camera=cam, capture=("ssao",))
                    .intermediates["ssao"].astype(np.float64))
    conv = np.mean(conv, axis=0)
    assert np.abs(c["ssao"] - conv).mean() < 0.75 * np.abs(raws[2] - conv).mean()


def test_split_spends_a_share_of_the_samples_and_converges_to_the_full_count(runtime):
    """temporal.split = 4: each accumulated frame's SSGI takes 2 of the 8 rays and GTAO 2 of its 4 slices (its
    least; a single frame and an effect left out of the accumulation keep all); on a still camera the accumulated
    frames end nearer the estimator's converged result than one frame at full samples without accumulation, for
    AO and GI alike."""
    from clfx.passes.ssao import SsaoPass
    from clfx.passes.ssgi import SsgiPass
    from clfx.temporal import TemporalFrame

    s = _settings(weights="box", split=4)
    state = TemporalFrame(frame=2, offset=(0.25, 0.5), slot=0, slots=2)
    ao, gi = SsaoPass(s), SsgiPass(s)
    assert ao.per_frame("ssao", s.ssao_slices) == 4 and gi.per_frame("ssgi", s.ssgi_ray_count) == 8  # no state
    ao.temporal = gi.temporal = state
    assert ao.per_frame("ssao", s.ssao_slices) == 1 and gi.per_frame("ssgi", s.ssgi_ray_count) == 2
    assert ao.per_frame("ssao", 3) == 1 and ao.per_frame("ssao", 16, least=4) == 4
    from tests.helpers import run_passes
    from tests.test_ssao import demo_gbuffer
    gb, gcam = demo_gbuffer(runtime, 32, 24)
    gtao = SsaoPass(s, gcam)
    gtao.temporal = state
    _, plan = run_passes(runtime, [gtao], {"depth": gb["depth"], "normals": gb["normals"]}, outputs=("ssao_raw",))
    assert int(dict(plan.plan.steps[0].args)["slices"].value[0]) == 2
    s.temporal.ssgi = False
    assert gi.per_frame("ssgi", s.ssgi_ray_count) == 8
    s.temporal.ssgi = True
    cam = _camera(0)
    seq = FrameProcessor(runtime, s, dither_bits=0).sequence(())
    for f in range(1, 9):
        acc = seq.demo(W, H, f, camera=cam, capture=("ssao", "ssgi")).intermediates
    full = FrameProcessor(runtime, _settings(False), dither_bits=0).demo(W, H, camera=cam, capture=("ssao", "ssgi"))
    conv = []
    for seed in range(1, 9):
        one = _settings(False)
        one.noise_seed = seed
        conv.append(FrameProcessor(runtime, one, dither_bits=0).demo(W, H, camera=cam, capture=("ssao", "ssgi"))
                    .intermediates)
    for k, share in (("ssao", 0.8), ("ssgi", 1.0)):  # (measured on PoCL: 0.41x and 0.89x)
        c = np.mean([v[k].astype(np.float64) for v in conv], axis=0)
        assert np.abs(acc[k] - c).mean() < share * np.abs(full.intermediates[k] - c).mean(), k


def test_a_single_frame_is_processed_as_before(runtime):
    """FrameProcessor.process without a sequence (the Python API's single frame) ignores temporal settings."""
    s = _settings()
    plain = FrameProcessor(runtime, _settings(False), dither_bits=0).demo(W, H, camera=_camera(1))
    alone = FrameProcessor(runtime, s, dither_bits=0).demo(W, H, camera=_camera(1))
    np.testing.assert_array_equal(plain.image, alone.image)
    assert "SsaoTemporalPass" not in alone.pass_times_ms


def test_frame_offsets_follow_r2():
    assert frame_offset(0) == (0.5, 0.5)
    for f in (1, 7, 1001, 123456):
        for k in (0, 1):
            want = (0.5 + f * R2_STEP[k]) % 1.0
            assert frame_offset(f)[k] == pytest.approx(want, abs=1e-9) and 0.0 <= frame_offset(f)[k] < 1.0
    # eight consecutive frames cover each quarter of the unit square
    pts = np.array([frame_offset(f) for f in range(10, 18)])
    quads = {(int(x * 2), int(y * 2)) for x, y in pts}
    assert len(quads) == 4


def test_history_window_cuts_and_size_changes():
    h = History(window=3)
    cam = _camera(1)
    seen = []
    for f in range(1, 7):
        tf = h.advance(f, cam)
        seen.append(tf)
        assert tf.slot not in {e.slot for e in tf.history} and 0 <= tf.slot < 4
    assert [e.frame for e in seen[-1].history] == [5, 4, 3]
    assert h.advance(7, cam, cut=True).history == ()  # a cut starts over
    assert [e.frame for e in h.advance(8, cam).history] == [7]
    assert h.advance(9, _camera(1, 48, 27)).history == ()  # another frame size starts over
    h.reset()
    assert h.advance(10, _camera(1, 48, 27)).history == ()
    jumpy = History(window=3, cut_camera=1.0)
    jumpy.advance(1, _camera(1))
    assert len(jumpy.advance(2, _camera(2)).history) == 1
    far = Camera.look_at(W, H, 50.0, eye=(5.0, 1.5, 0.0), target=(0.0, 0.9, -4.0))
    assert jumpy.advance(3, far).history == ()  # a camera jump farther than cut_camera: a cut
    table = seen[-1].table(cam)
    assert table.shape == (3, 20) and table.dtype == np.float32
    np.testing.assert_allclose(table[0, :12].reshape(3, 4), np.eye(4)[:3], atol=1e-6)  # the same camera: identity


def test_run_order_brings_the_earlier_frames_of_a_chunk():
    shot = list(range(1, 21))
    assert run_order(shot, [1, 2, 3], 4) == [(1, True), (2, True), (3, True)]
    assert run_order(shot, [10, 11], 4) == [(6, False), (7, False), (8, False), (9, False), (10, True), (11, True)]
    assert run_order(shot, [15, 16], 4, cuts=(14,)) == [(14, False), (15, True), (16, True)]  # not across a cut
    assert run_order(shot, [14], 4, cuts=(14,)) == [(14, True)]
    assert run_order([1, 3, 5, 7, 9], [7], 2) == [(3, False), (5, False), (7, True)]  # the shot's own frames


def _shot(tmp_path, frames=13, cut=9, size="48x27"):
    r = subprocess.run([sys.executable, "-m", "tools.make_demo_sequence", str(tmp_path / "shot"), "--frames", str(frames),
                        "--size", size, "--cut-frame", str(cut), "--pan", "0.04"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return tmp_path / "shot"


def _exr(path):
    from clfx.io import read_image_file

    part = read_image_file(str(path)).parts[0]
    return np.stack([part.channels[c] for c in sorted(part.channels)], -1)


def test_every_chunking_writes_the_same_pixels(tmp_path):
    """A sequential run against --chunk K/N (N = 13, 3 and 2: parts of 1, 4-5 and 6-7 frames), farm tasks'
    --frame ranges of 1, 5 and 12 frames with the shot analysis, and a local Dask cluster with --chunk-size 1, 5
    and 12: pixel-identical outputs and AOVs (EXR float), across a cut."""
    pytest.importorskip("distributed", reason="the cluster part needs clfx[cluster] (in clfx[test])")
    from tests.test_cli import clfx

    shot = _shot(tmp_path)
    common = [shot / "demo.%04d.exr", "--camera", shot / "demo.%04d.json", "--ssao", "--ssgi", "--temporal",
              "--temporal-frames", "4", "--bits", "float", "--linear", "--aov", "ssao,ssgi", "--aov-files", "layers"]
    r = clfx("process", *common, "-o", tmp_path / "all" / "o.%04d.exr", "--frames", "1-13")
    assert r.returncode == 0, r.stderr
    analysis = tmp_path / "all" / "o.analysis.json"
    assert analysis.exists() and "cuts at 9" in r.stderr
    ref = {f: (_exr(tmp_path / "all" / f"o.{f:04d}.exr"), _exr(tmp_path / "all" / f"o.{f:04d}.aovs.exr"))
           for f in range(1, 14)}
    runs = {"chunk": [], "farm": [], "cluster": []}
    for size in (1, 5, 12):
        n = math.ceil(13 / size)
        for k in range(1, n + 1) if size != 1 else (4, 10):  # size 1: a frame after the history fills, one after the cut
            out = tmp_path / f"chunk{size}" / "o.%04d.exr"
            r = clfx("process", *common, "-o", out, "--frames", "1-13", "--chunk", f"{k}/{n}", "--shot-analysis",
                     analysis)
            assert r.returncode == 0, r.stderr
        runs["chunk"].append(tmp_path / f"chunk{size}")
        first = 6 if size != 12 else 2  # a farm task: a frame range; the shot comes from the analysis
        out = tmp_path / f"farm{size}" / "o.%04d.exr"
        r = clfx("process", *common, "-o", out, "--frames", f"{first}-{min(13, first + size - 1)}", "--shot-analysis",
                 analysis)
        assert r.returncode == 0, r.stderr
        runs["farm"].append(tmp_path / f"farm{size}")
    for size in (1, 5, 12):
        out = tmp_path / f"cluster{size}" / "o.%04d.exr"
        r = clfx("process", *common, "-o", out, "--frames", "1-13", "--shot-analysis", analysis, "--cluster",
                 "local:2", "--chunk-size", str(size))
        assert r.returncode == 0, r.stderr
        runs["cluster"].append(tmp_path / f"cluster{size}")
    checked = 0
    for kind, folders in runs.items():
        for folder in folders:
            for f in range(1, 14):
                p = folder / f"o.{f:04d}.exr"
                if p.exists():
                    np.testing.assert_array_equal(_exr(p), ref[f][0], err_msg=f"{kind} {folder.name} frame {f}")
                    np.testing.assert_array_equal(_exr(folder / f"o.{f:04d}.aovs.exr"), ref[f][1])
                    checked += 1
    assert checked == (2 + 13 + 13) + (1 + 5 + 12) + 3 * 13  # --chunk; farm ranges; cluster


def test_bad_shots_reset_the_history_or_fail_in_one_line(tmp_path):
    """A missing frame: skipped, and the next frame starts a new history (the same pixels as a run that starts
    there); a missing camera: that frame fails in one line; a frame of another size: its own history."""
    from tests.test_cli import clfx

    shot = _shot(tmp_path, frames=8, cut=99)
    common = ["--camera", shot / "demo.%04d.json", "--ssao", "--temporal", "--temporal-frames", "3",
              "--temporal-weights", "tapered", "--bits", "float", "--linear"]
    (shot / "demo.0004.exr").rename(tmp_path / "away.exr")
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "gap" / "o.%04d.exr", "--frames", "1-8",
             "--skip-missing")
    assert r.returncode != 0 and "demo.0004.exr: no such file" in r.stderr, r.stderr
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "from5" / "o.%04d.exr", "--frames", "5-8")
    assert r.returncode == 0, r.stderr
    for f in range(5, 9):  # after the gap the history holds frames 5.. only
        np.testing.assert_array_equal(_exr(tmp_path / "gap" / f"o.{f:04d}.exr"),
                                      _exr(tmp_path / "from5" / f"o.{f:04d}.exr"))
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "part" / "o.%04d.exr", "--frames", "6-8",
             "--shot-analysis", tmp_path / "gap" / "o.analysis.json")
    assert r.returncode == 0, r.stderr
    for f in range(6, 9):  # a chunk's earlier frames meet the same gap (the analysis lists frame 4 as missing)
        np.testing.assert_array_equal(_exr(tmp_path / "part" / f"o.{f:04d}.exr"),
                                      _exr(tmp_path / "gap" / f"o.{f:04d}.exr"))
    (tmp_path / "away.exr").rename(shot / "demo.0004.exr")
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "full" / "o.%04d.exr", "--frames", "1-8")
    assert r.returncode == 0, r.stderr
    (shot / "demo.0006.json").rename(tmp_path / "away.json")
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "nocam" / "o.%04d.exr", "--frames", "1-8")
    assert r.returncode != 0 and "demo.0006.json" in r.stderr.strip().splitlines()[-1], r.stderr
    assert not (tmp_path / "nocam").exists()  # the shot is metered first: nothing is written
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "nocam" / "o.%04d.exr", "--frames", "1-8",
             "--keep-going", "--shot-analysis", tmp_path / "full" / "o.analysis.json")
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if "frame 6" in ln and "demo.0006.json" in ln]
    assert len(lines) == 1, r.stderr
    assert not (tmp_path / "nocam" / "o.0006.exr").exists()
    for f in (1, 2, 3, 4, 5):
        np.testing.assert_array_equal(_exr(tmp_path / "nocam" / f"o.{f:04d}.exr"),
                                      _exr(tmp_path / "full" / f"o.{f:04d}.exr"))
    # after the frame without a camera the history starts again: frame 7 as a run that starts at 7
    r = clfx("process", shot / "demo.%04d.exr", *common, "-o", tmp_path / "from7" / "o.%04d.exr", "--frames", "7-8")
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(_exr(tmp_path / "nocam" / "o.0007.exr"), _exr(tmp_path / "from7" / "o.0007.exr"))


def test_reference_of_a_shot_renders_each_frame_through_its_camera(tmp_path, runtime):
    from clfx.graph import RenderGraph
    from clfx.passes.reference import ReferencePass
    from tests.test_cli import clfx

    shot = _shot(tmp_path, frames=3, cut=3)
    r = clfx("reference", "ao", "-o", tmp_path / "ref" / "ao.%04d.exr", "--camera", shot / "demo.%04d.json",
             "--frames", "1-3", "--size", "48x27", "--spp", "16")
    assert r.returncode == 0, r.stderr
    imgs = [_exr(tmp_path / "ref" / f"ao.{f:04d}.exr") for f in (1, 2, 3)]
    for f, img in zip((1, 2, 3), imgs):
        g = RenderGraph()
        g.add_pass(ReferencePass("ao", camera=Camera.from_json(shot / f"demo.{f:04d}.json", 48, 27), spp=16))
        g.add_output("reference")
        want = g.compile(runtime, 48, 27).execute()["reference"]
        np.testing.assert_allclose(img, want[..., [3, 2, 1, 0]], atol=1e-6)  # (channels A, B, G, R)
    assert np.abs(imgs[2] - imgs[1]).mean() > 10 * np.abs(imgs[1] - imgs[0]).mean()  # the cut: another view
    bad = clfx("reference", "ao", "-o", tmp_path / "x.%04d.exr", "--camera", shot / "demo.%04d.json", "--size", "48x27")
    assert bad.returncode == 2 and "needs --frames" in bad.stderr


def _demo_gbuffer(runtime, cam):
    from clfx.graph import RenderGraph
    from clfx.passes.demo_scene import DemoScenePass

    g = RenderGraph()
    g.add_pass(DemoScenePass(cam))
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    return g.compile(runtime, cam.width, cam.height).execute()


def _motion_from_cameras(depth, cam, prev):
    """Exact motion vectors of a still scene: this pixel's centre minus where its surface was in ``prev``."""
    from tests.reference.screen_space import project, view_pos

    y, x = np.mgrid[0:depth.shape[0], 0:depth.shape[1]] + 0.5
    d = np.where(np.isfinite(depth) & (depth < 1e9), depth, 1.0)
    p = view_pos(x, y, d, (cam.fx, cam.fy, cam.cx, cam.cy))
    world = p @ np.linalg.inv(cam.world_to_view)[:3, :3].T + np.linalg.inv(cam.world_to_view)[:3, 3]
    q = world @ np.asarray(prev.world_to_view)[:3, :3].T + np.asarray(prev.world_to_view)[:3, 3]
    u, v = project(q, (prev.fx, prev.fy, prev.cx, prev.cy))
    return np.stack([x - u, y - v], -1).astype(np.float32)


def test_motion_vectors_are_followed_back_and_match_the_cameras(runtime):
    """With a motion input the pixels are followed back along the vectors (against the NumPy reference); on a
    still scene with exact vectors the result is the cameras' reprojection's, nearly everywhere."""
    from tests.reference.temporal import temporal_accumulate_motion

    s = _settings(frames=3)
    s.ssgi_enabled = False
    cos_tol = math.cos(math.radians(s.temporal.normal_tolerance))
    by_motion = FrameProcessor(runtime, s, dither_bits=0).sequence(())
    by_camera = FrameProcessor(runtime, s, dither_bits=0).sequence(())
    done = []
    for f in range(1, 6):
        cam = _camera(f)
        gb = _demo_gbuffer(runtime, cam)
        mv = _motion_from_cameras(gb["depth"], cam, _camera(f - 1))
        inputs = {"scene_color": gb["scene_color"], "depth": gb["depth"], "normals": gb["normals"]}
        a = by_motion.process({**inputs, "motion": mv}, frame=f, camera=cam, capture=("ssao@1", "ssao"))
        b = by_camera.process(inputs, frame=f, camera=cam, capture=("ssao",))
        assert "SsaoTemporalPass" in a.pass_times_ms
        c = a.intermediates
        hist = [(r, g["depth"], g["normals"], m) for r, g, m in reversed(done[-3:])]
        want = temporal_accumulate_motion(c["ssao@1"], gb["depth"], gb["normals"], mv, hist,
                                          s.temporal.motion_depth_tolerance, cos_tol, taper=TAPER, clip=s.temporal.clip)
        err = np.abs(c["ssao"].astype(np.float64) - want)
        assert np.mean(err > 1e-3) <= 0.005, (f, float(err.max()))
        close = np.abs(c["ssao"].astype(np.float64) - b.intermediates["ssao"].astype(np.float64)) < 2e-3
        assert close.mean() > 0.95, (f, float(close.mean()))
        done.append((c["ssao@1"], gb, mv))


def test_motion_vectors_are_read_from_blender_and_arnold_files(tmp_path):
    from clfx.errors import InputError
    from clfx.io import read_frame, write_image

    rng = np.random.default_rng(3)
    rgb = rng.uniform(0, 1, (6, 8, 3)).astype(np.float32)
    mv = rng.uniform(-3, 3, (6, 8, 2)).astype(np.float32)
    blender = np.concatenate([rgb, np.ones((6, 8, 1), np.float32), mv, -mv], -1)  # Vector: (now - before), y up
    write_image(str(tmp_path / "b.exr"), blender, "float", channel_names=(
        "ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B", "ViewLayer.Combined.A",
        "ViewLayer.Vector.X", "ViewLayer.Vector.Y", "ViewLayer.Vector.Z", "ViewLayer.Vector.W"))
    fr = read_frame([str(tmp_path / "b.exr")])
    np.testing.assert_array_equal(fr.motion, np.stack([mv[..., 0], -mv[..., 1]], -1))  # clfx: y down
    assert "ViewLayer.Vector.X" in fr.sources["motion"] and "y-up" in fr.sources["motion"]
    arnold = np.concatenate([rgb, np.ones((6, 8, 1), np.float32), mv, np.zeros((6, 8, 1), np.float32)], -1)
    write_image(str(tmp_path / "a.exr"), arnold, "float",
                channel_names=("R", "G", "B", "A", "motionvector.R", "motionvector.G", "motionvector.B"))
    fr = read_frame([str(tmp_path / "a.exr")], motion_convention="y-down")
    np.testing.assert_array_equal(fr.motion, mv)
    assert read_frame([str(tmp_path / "a.exr")]).motion[..., 1].tolist() == (-mv[..., 1]).tolist()
    with pytest.raises(InputError, match="no channel 'Speed' found for motion"):
        read_frame([str(tmp_path / "a.exr")], motion="Speed")


def test_the_kernels_half_conversions_are_exact(runtime):
    """temporal.cl converts half floats by integer operations (Intel's CPU compiler vectorises no kernel with two
    of OpenCL's own): bit for bit numpy's float16 (round to nearest even), over every half and many floats."""
    import pyopencl as cl

    src = (ROOT / "clfx" / "kernels" / "temporal.cl").read_text() + """
__kernel void roundtrip(__global const float* f, __global ushort* h, __global const ushort* hs, __global float* back)
{
    int i = get_global_id(0);
    h[i] = temporal_f2h(f[i]);
    back[i] = temporal_h2f(hs[i]);
}"""
    opts = ["-I", str(ROOT / "clfx" / "kernels"), "-DNORMALS_CH=4", "-DNORMALS_HALF=0", "-DSRC_CH=1", "-DSRC_HALF=1",
            "-DOUT_CH=1", "-DOUT_HALF=1", "-DMOTION=0"]
    prg = cl.Program(runtime.context, src).build(options=opts)
    rng = np.random.default_rng(0)
    halves = np.arange(65536, dtype=np.uint16)
    with np.errstate(all="ignore"):  # (NaN halves and overflowing floats are the point)
        floats = np.concatenate([halves.view(np.float16).astype(np.float32),  # every half exactly
                                 rng.uniform(-70000, 70000, 20000), 2.0 ** rng.uniform(-30, 17, 20000),
                                 -(2.0 ** rng.uniform(-30, 17, 20000)),
                                 [np.inf, -np.inf, np.nan, 65519.99, 65520.0, 2.0 ** -25, 2.0 ** -24 * 1.5, 1e-8]]
                                ).astype(np.float32)
        want_h = floats.astype(np.float16).view(np.uint16)
        want_back = halves.view(np.float16).astype(np.float32)
    n = max(len(floats), len(halves))
    f = np.zeros(n, np.float32)
    f[:len(floats)] = floats
    hs = np.zeros(n, np.uint16)
    hs[:len(halves)] = halves
    mf = cl.mem_flags
    q = cl.CommandQueue(runtime.context)
    bf = cl.Buffer(runtime.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=f)
    bhs = cl.Buffer(runtime.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=hs)
    bh = cl.Buffer(runtime.context, mf.WRITE_ONLY, n * 2)
    bb = cl.Buffer(runtime.context, mf.WRITE_ONLY, n * 4)
    prg.roundtrip(q, (n,), None, bf, bh, bhs, bb)
    h, back = np.empty(n, np.uint16), np.empty(n, np.float32)
    cl.enqueue_copy(q, h, bh)
    cl.enqueue_copy(q, back, bb)
    h, back = h[:len(floats)], back[:len(halves)]
    nan = np.isnan(floats)
    np.testing.assert_array_equal(h[~nan], want_h[~nan])
    assert np.all((h[nan] & 0x7C00) == 0x7C00) and np.all(h[nan] & 0x3FF)  # a NaN stays a NaN
    same = (back == want_back) | (np.isnan(back) & np.isnan(want_back))
    assert same.all()
