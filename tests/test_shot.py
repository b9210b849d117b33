"""Shot analysis (clfx/shot.py, histogram.cl): the histogram kernel vs NumPy, metering, cuts, the exposure curve."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from clfx.errors import InputError, SettingsError
from clfx.analysis import analyze, luminance_histogram
from clfx.shot import (HIST_BINS, HIST_HI, HIST_LO, AutoExposure, ShotAnalysis, detect_cuts,
                       exposure_curve, histogram_distance, metered_ev)

LUMA = np.array([0.2126, 0.7152, 0.0722])


def _np_histogram(img, bins=HIST_BINS, lo=HIST_LO, hi=HIST_HI):
    """Independent count in float64: bin floor((log2 L - lo) / (hi - lo) * bins), clamped; L <= 0 or not finite: 0."""
    lum = img[..., :3].astype(np.float64) @ LUMA
    ok = np.isfinite(lum) & (lum > 0)
    b = np.zeros(lum.shape, int)
    with np.errstate(divide="ignore", invalid="ignore"):
        b[ok] = np.clip(np.floor((np.log2(lum[ok]) - lo) / (hi - lo) * bins), 0, bins - 1)
    return np.bincount(b.ravel(), minlength=bins)


def test_histogram_kernel_matches_numpy(runtime):
    rng = np.random.default_rng(5)
    img = (2.0 ** rng.uniform(-20, 20, (37, 53, 4))).astype(np.float32)
    for k, v in enumerate((0.0, -1.0, np.inf, np.nan, -2.0, 1e-30)):
        img[0, k, :3] = v  # black, negative, infinite, not a number, negative, below the range
    got = luminance_histogram(runtime, img)
    want = _np_histogram(img)
    assert got.sum() == img.shape[0] * img.shape[1]  # every pixel counted once
    # float32 log2 against float64 at a bin edge may move a pixel to the next bin: a handful at most
    assert np.abs(got - want).sum() <= 4, np.nonzero(got != want)
    assert got[0] >= 6 and want[0] >= 6  # black, negative, not-finite and too-dark pixels count in bin 0


def test_histogram_is_deterministic_and_needs_no_alpha(runtime):
    rng = np.random.default_rng(6)
    img = rng.uniform(0, 4, (64, 96, 3)).astype(np.float32)
    a, b = luminance_histogram(runtime, img), luminance_histogram(runtime, img)
    np.testing.assert_array_equal(a, b)  # integer atomics: the same counts whatever order the work-items ran in
    assert a.sum() == 64 * 96 and np.abs(a - _np_histogram(img)).sum() <= 4


def test_metering_of_one_grey_is_its_ev():
    img_ev = -1.0
    h = np.zeros(HIST_BINS, np.int64)
    width = (HIST_HI - HIST_LO) / HIST_BINS
    h[int((img_ev - HIST_LO) / width)] = 1000
    centre = HIST_LO + (int((img_ev - HIST_LO) / width) + 0.5) * width
    assert metered_ev(h, 0.1, 0.9) == pytest.approx(centre)


def test_metering_ignores_what_lies_outside_the_percentiles():
    h = np.zeros(HIST_BINS, np.int64)
    h[10], h[64], h[120] = 50, 900, 50  # 5 % very dark, 5 % very bright, 90 % at one level
    centre = HIST_LO + 64.5 * (HIST_HI - HIST_LO) / HIST_BINS
    assert metered_ev(h, 0.1, 0.9) == pytest.approx(centre)
    assert metered_ev(h, 0.0, 1.0) != pytest.approx(centre)


def test_histogram_distance_sees_shape_not_brightness():
    rng = np.random.default_rng(8)
    lum = 2.0 ** rng.normal(-2.0, 1.5, 20000)
    h = lambda v: np.histogram(np.log2(v), bins=HIST_BINS, range=(HIST_LO, HIST_HI))[0]  # noqa: E731
    assert histogram_distance(h(lum), 2 * h(lum)) == 0.0  # the counts' scale does not matter
    assert histogram_distance(h(lum), h(lum * 8.0)) < 0.02  # 3 stops brighter: the same shape
    other = 2.0 ** np.concatenate([rng.normal(-5.0, 0.3, 10000), rng.normal(1.0, 0.3, 10000)])  # two levels
    assert histogram_distance(h(lum), h(other)) > 0.5  # another picture


def _spikes(*levels):
    out = np.zeros(HIST_BINS)
    for bin_, n in levels:
        out[bin_] += n
    return out


def test_cuts_from_histogram_depth_and_camera():
    m = AutoExposure()
    one, two = _spikes((60, 100)), _spikes((40, 50), (90, 50))  # one level; two far apart
    bright = _spikes((80, 100))  # one level, 5 stops brighter: a light change, not a cut
    hist = np.stack([one, one, bright, two, two, two, two])
    cam = [np.eye(4) for _ in range(7)]
    cam[6] = np.eye(4)
    cam[6][:3, 3] = (0.0, 0.0, 5.0)  # the camera jumps 5 m
    depth = [10.0, 10.0, 10.0, 10.0, 10.0, 2.0, 2.0]  # the depth drops 2.3 stops at 5
    assert detect_cuts(hist, depth, cam, m) == [3, 5, 6]
    assert detect_cuts(hist, [None] * 7, [None] * 7, m) == [3]


def test_exposure_settles_at_its_speed_without_overshoot():
    m = AutoExposure(speed_up=2.0, speed_down=1.0, fps=10.0)
    metered = [0.0] * 10 + [-4.0] * 40  # the scene darkens by 4 stops: exposure must rise by 4 EV
    e = exposure_curve(metered, [], m)
    start = _target(0.0, m)
    assert e[:10] == [pytest.approx(start)] * 10  # constant brightness: one exposure
    rise = np.diff(e[9:])
    assert np.all(rise <= 2.0 / 10.0 + 1e-12) and np.all(rise >= -1e-12)  # at most speed_up / fps per frame
    assert max(e) <= start + 4.0 + 1e-12  # no overshoot
    settled = next(i for i, v in enumerate(e) if abs(v - (start + 4.0)) < 1e-9)
    assert settled == 10 + 19  # 4 EV at 2 EV/s and 10 fps: 20 frames after the step
    down = exposure_curve([0.0] * 5 + [3.0] * 40, [], m)
    assert np.all(np.diff(down) >= -1.0 / 10.0 - 1e-12) and min(down) >= _target(3.0, m) - 1e-12


def test_a_cut_resets_the_exposure():
    m = AutoExposure(fps=24.0)
    metered = [0.0] * 5 + [-5.0] * 5
    slow = exposure_curve(metered, [], m)
    cut = exposure_curve(metered, [5], m)
    assert slow[5] < _target(-5.0, m) - 1.0  # across no cut it adapts gradually
    assert cut[5] == pytest.approx(_target(-5.0, m))  # a new shot starts at its own level


def test_look_ahead_starts_adapting_before_the_change():
    m = AutoExposure(look_ahead=6)
    e = exposure_curve([0.0] * 12 + [-3.0] * 12, [], m)
    assert e[8] > e[0]  # it rises before frame 12


def test_exposure_is_clamped():
    m = AutoExposure(min_ev=-2.0, max_ev=2.0)
    assert exposure_curve([-20.0], [], m) == [2.0] and exposure_curve([20.0], [], m) == [-2.0]


def _target(metered, m):
    return min(max(m.compensation + math.log2(0.18) - metered, m.min_ev), m.max_ev)


def test_analyze_a_shot_with_a_cut_and_its_json_round_trip(runtime, tmp_path):
    rng = np.random.default_rng(2)
    base = rng.uniform(0.05, 0.5, (24, 32, 3)).astype(np.float32)
    other = np.where(rng.uniform(size=(24, 32, 1)) < 0.5, 0.01, 6.0).astype(np.float32) * np.ones(3, np.float32)
    shots = {f: (base if f < 1005 else other, None, None) for f in range(1001, 1010)}
    res = analyze(runtime, list(shots), lambda f: shots[f])
    assert res.cuts == [1005]  # another picture
    assert res.exposure[:4] == [pytest.approx(res.exposure[0])] * 4  # constant brightness, constant exposure
    assert res.exposure_of(1005) == pytest.approx(_target(res.metered[4], res.metering))  # reset at the cut
    brighter = {f: (base * (1.0 if f < 1005 else 12.0), None, None) for f in range(1001, 1010)}
    light = analyze(runtime, list(brighter), lambda f: brighter[f])
    assert light.cuts == []  # the same picture, brighter: a light change, which the exposure follows at its speed
    assert light.exposure_of(1005) == pytest.approx(light.exposure[0] - light.metering.speed_down / 24.0)
    path = tmp_path / "shot.json"
    res.save(path)
    back = ShotAnalysis.load(path)
    assert back.frames == res.frames and back.cuts == res.cuts and back.exposure == res.exposure
    np.testing.assert_array_equal(back.histograms, res.histograms)
    with pytest.raises(InputError, match="not in the shot analysis"):
        back.exposure_of(999)


def test_analyze_refuses_frames_of_another_size_and_bad_files(runtime, tmp_path):
    frames = {1: (np.ones((8, 8, 3), np.float32), None, None), 2: (np.ones((8, 9, 3), np.float32), None, None)}
    with pytest.raises(InputError, match="frame 2 is 9x8; the shot's first frame is 8x8"):
        analyze(runtime, [1, 2], lambda f: frames[f])
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "something else"}')
    with pytest.raises(InputError, match="not a clfx-shot-analysis/1 file"):
        ShotAnalysis.load(bad)
    with pytest.raises(SettingsError, match="low_percentile"):
        AutoExposure(low_percentile=0.9, high_percentile=0.1).check()


def test_clfx_analyze_meters_a_sequence_with_a_cut(tmp_path):
    from clfx.io import write_image
    from tests.test_cli import clfx

    rng = np.random.default_rng(3)
    base = rng.uniform(0.02, 0.3, (18, 24, 3)).astype(np.float32)
    other = 16.0 * np.where(rng.uniform(size=(18, 24, 1)) < 0.5, 0.002, 0.3).astype(np.float32) * np.ones(3, np.float32)
    for f in range(1, 7):
        write_image(str(tmp_path / f"shot.{f:04d}.exr"), base if f <= 3 else other, "half")
    r = clfx("analyze", tmp_path / "shot.####.exr", "-o", tmp_path / "shot.json", "--speed-up", "2")
    assert r.returncode == 0, r.stderr
    assert "6 frames metered" in r.stderr and "cuts at 4" in r.stderr
    res = ShotAnalysis.load(tmp_path / "shot.json")
    assert res.frames == [1, 2, 3, 4, 5, 6] and res.cuts == [4] and res.metering.speed_up == 2.0
    assert res.exposure[3] == pytest.approx(math.log2(0.18) - res.metered[3])  # reset to its own level at once
    assert abs(res.exposure[3] - res.exposure[2]) > 1.0
    bad = clfx("analyze", tmp_path / "shot.0001.exr", "-o", tmp_path / "x.json")
    assert bad.returncode == 2 and "frame token" in bad.stderr and not (tmp_path / "x.json").exists()
    none = clfx("analyze", tmp_path / "other.####.exr", "-o", tmp_path / "x.json")
    assert none.returncode != 0 and "no frames" in none.stderr and len(none.stderr.strip().splitlines()) == 1


def _analysis(tmp_path, frames, exposure):
    res = ShotAnalysis(list(frames), np.zeros((len(frames), HIST_BINS), np.int64), [0.0] * len(frames), [],
                       list(exposure))
    path = tmp_path / "shot.json"
    res.save(path)
    return path


def test_postprocess_applies_the_frames_exposure_from_the_analysis(runtime, tmp_path):
    from clfx.passes import PostProcessPass
    from clfx.settings import GraphicsSettings
    from tests.helpers import run_passes

    s = GraphicsSettings()
    s.auto_exposure.shot_analysis = str(_analysis(tmp_path, [10, 11, 12], [0.0, 1.0, -1.5]))
    s.auto_exposure.enabled = True
    s.color_grading.exposure = 0.5  # manual exposure adds on top
    img = np.full((4, 5, 4), 0.25, np.float32)
    img[..., 3] = 1.0
    for frame, ev in ((10, 0.0), (11, 1.0), (12, -1.5)):
        out, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0, linear=True)], {"scene_color": img},
                            frame=frame)
        np.testing.assert_allclose(out["output"][..., :3], 0.25 * 2.0 ** (ev + 0.5), rtol=1e-6)


def test_a_frame_the_analysis_lacks_is_refused(runtime, tmp_path):
    from clfx.pipeline import FrameProcessor
    from clfx.settings import GraphicsSettings

    s = GraphicsSettings()
    s.auto_exposure.shot_analysis = str(_analysis(tmp_path, [1, 2], [0.0, 0.0]))
    s.auto_exposure.enabled = True
    proc = FrameProcessor(runtime, s)
    proc.demo(16, 9, frame=2)
    with pytest.raises(InputError, match="frame 3 is not in the shot analysis"):
        proc.demo(16, 9, frame=3)
    on = GraphicsSettings()
    on.auto_exposure.enabled = True
    with pytest.raises(SettingsError, match="needs auto_exposure.shot_analysis"):
        FrameProcessor(runtime, on).demo(16, 9)


def test_auto_exposure_follows_a_shot_across_its_cut_and_chunks_alike(tmp_path):
    pytest.importorskip("distributed", reason="the cluster part needs clfx[cluster] (in clfx[test])")
    from clfx.io import read_image_file, write_image
    from tests.test_cli import clfx

    def rgb(path):
        ch = read_image_file(str(path)).parts[0].channels
        return np.stack([ch["R"], ch["G"], ch["B"]], -1)

    rng = np.random.default_rng(4)
    base = rng.uniform(0.02, 0.3, (12, 16, 3)).astype(np.float32)
    other = 16.0 * np.where(rng.uniform(size=(12, 16, 1)) < 0.5, 0.005, 0.3).astype(np.float32) * np.ones(3, np.float32)
    for f in range(1, 7):
        write_image(str(tmp_path / f"in.{f:04d}.exr"), base if f <= 3 else other, "half")
    assert clfx("analyze", tmp_path / "in.####.exr", "-o", tmp_path / "shot.json").returncode == 0
    common = ["--auto-exposure", "--shot-analysis", tmp_path / "shot.json", "--linear", "--bits", "float"]
    r = clfx("process", tmp_path / "in.####.exr", "-o", tmp_path / "all.####.exr", "--frames", "1-6", *common)
    assert r.returncode == 0, r.stderr
    r = clfx("process", tmp_path / "in.####.exr", "-o", tmp_path / "part.####.exr", "--frames", "4-6", *common)
    assert r.returncode == 0, r.stderr
    shot = ShotAnalysis.load(tmp_path / "shot.json")
    assert shot.cuts == [4]
    for f in range(1, 7):  # each frame scaled by its own exposure: the whole step at the cut, at once
        np.testing.assert_allclose(rgb(tmp_path / f"all.{f:04d}.exr"),
                                   rgb(tmp_path / f"in.{f:04d}.exr") * 2.0 ** shot.exposure_of(f), rtol=2e-3)
    for f in range(4, 7):  # a chunk of the shot gets the same exposure as the whole run
        np.testing.assert_array_equal(rgb(tmp_path / f"part.{f:04d}.exr"), rgb(tmp_path / f"all.{f:04d}.exr"))
    r = clfx("process", tmp_path / "in.####.exr", "-o", tmp_path / "dask.####.exr", "--frames", "1-6", *common,
             "--cluster", "local:2", "--chunk-size", "1")
    assert r.returncode == 0, r.stderr
    for f in range(1, 7):  # and so does every frame on a cluster, one frame a chunk
        np.testing.assert_array_equal(rgb(tmp_path / f"dask.{f:04d}.exr"), rgb(tmp_path / f"all.{f:04d}.exr"))
    bad = clfx("process", tmp_path / "in.####.exr", "-o", tmp_path / "x.####.exr", "--frames", "1-7", *common)
    assert bad.returncode != 0 and "frame 7" in bad.stderr


def test_the_exposure_plot_tool(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from clfx.io import read_image_file

    path = _analysis(tmp_path, [1, 2, 3, 4], [0.0, 0.5, 1.0, -1.0])
    root = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-m", "tools.exposure_plot", str(path), "-o", str(tmp_path / "p.png"),
                        "--size", "300x120"], capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stderr
    img = read_image_file(str(tmp_path / "p.png"))
    assert (img.width, img.height) == (300, 120)
    (tmp_path / "bad.json").write_text("{}")
    r = subprocess.run([sys.executable, "-m", "tools.exposure_plot", str(tmp_path / "bad.json"), "-o",
                        str(tmp_path / "q.png")], capture_output=True, text=True, cwd=root)
    assert r.returncode == 1 and "not a clfx-shot-analysis/1 file" in r.stderr and not (tmp_path / "q.png").exists()


def test_clfx_process_meters_the_shot_itself_and_a_resumed_run_keeps_it(tmp_path):
    from clfx.cli.shot import analysis_path
    from clfx.io import write_image
    from tests.test_cli import clfx

    assert analysis_path("out/shot.%04d.exr") == Path("out/shot.analysis.json")
    assert analysis_path("out/####.png") == Path("out/shot.analysis.json")
    rng = np.random.default_rng(9)
    base = rng.uniform(0.02, 0.3, (10, 14, 3)).astype(np.float32)
    for f in range(1, 6):
        write_image(str(tmp_path / f"in.{f:04d}.exr"), base * 2.0 ** (f - 1), "half")  # a light change
    out = tmp_path / "out" / "o.####.exr"
    r = clfx("process", tmp_path / "in.####.exr", "-o", out, "--frames", "1-5", "--auto-exposure", "--linear")
    assert r.returncode == 0, r.stderr
    made = tmp_path / "out" / "o.analysis.json"
    shot = ShotAnalysis.load(made)
    assert shot.frames == [1, 2, 3, 4, 5] and shot.cuts == [] and shot.exposure[4] < shot.exposure[0]
    stamp = made.stat().st_mtime_ns
    (tmp_path / "out" / "o.0005.exr").unlink()
    r = clfx("process", tmp_path / "in.####.exr", "-o", out, "--frames", "1-5", "--auto-exposure", "--linear",
             "--skip-existing")
    assert r.returncode == 0, r.stderr
    assert made.stat().st_mtime_ns == stamp  # the resumed run took the analysis of the first one
    chunk = clfx("process", tmp_path / "in.####.exr", "-o", out, "--frames", "1-5", "--auto-exposure", "--chunk", "1/2")
    assert chunk.returncode == 2 and "needs --shot-analysis" in chunk.stderr
    farm = clfx("farm", "--", tmp_path / "in.####.exr", "-o", out, "--frames", "1-5", "--auto-exposure")
    assert farm.returncode == 2 and "needs --shot-analysis" in farm.stderr
    ok = clfx("farm", "--", tmp_path / "in.####.exr", "-o", out, "--frames", "1-5", "--auto-exposure",
              "--shot-analysis", made)
    assert ok.returncode == 0, ok.stderr


def test_analyze_takes_its_metering_from_the_configuration(tmp_path):
    """clfx analyze reads auto_exposure.* from a config (as clfx process does); an option overrides it."""
    from clfx.io import write_image
    from tests.test_cli import clfx

    rng = np.random.default_rng(8)
    for f in range(1, 5):  # a step of 4 stops at frame 3: a cut at the default histogram threshold
        write_image(str(tmp_path / f"in.{f:04d}.exr"), rng.uniform(0.1, 0.2, (8, 8, 3)).astype(np.float32) *
                    (16.0 * rng.uniform(0.5, 1.5, (8, 8, 1)).astype(np.float32) if f >= 3 else 1.0), "half")
    (tmp_path / "c.toml").write_text("[graphics.auto_exposure]\ncut_histogram = 30.0\ncompensation = 1.5\n")
    runs = {"plain": [], "config": ["--config", tmp_path / "c.toml"],
            "option": ["--config", tmp_path / "c.toml", "--compensation", "-1", "--cut-histogram", "0.2"]}
    got = {}
    for name, extra in runs.items():
        r = clfx("analyze", tmp_path / "in.####.exr", "-o", tmp_path / f"{name}.json", *extra)
        assert r.returncode == 0, r.stderr
        got[name] = ShotAnalysis.load(tmp_path / f"{name}.json")
    assert got["plain"].cuts == [3] and got["config"].cuts == [] and got["option"].cuts == [3]
    assert got["config"].metering.compensation == 1.5 and got["option"].metering.compensation == -1.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[graphics.auto_exposure]\nlow_percentile = 2\n")
    r = clfx("analyze", tmp_path / "in.####.exr", "-o", tmp_path / "x.json", "--config", bad)
    assert r.returncode == 2 and "low_percentile" in r.stderr and not (tmp_path / "x.json").exists()
